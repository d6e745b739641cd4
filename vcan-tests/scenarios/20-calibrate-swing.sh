# shellcheck shell=bash
# 20-calibrate-swing: `sheetpilerd calibrate swing` (the live, hold-to-run swing test: a tilt
# pulse with the pile hanging, then 10 s of free swing fitted for its period and damping)
# against the plant, with the technician letting go of enable during the pulse's ramp once.
#
# The plant starts in the swing posture (boom end at A, the pile hanging plumb, its toe 0.5 m
# above the ground: [initial] and [soil] below), as `calibrate swing --plant` sets it up in
# process. Operator script: enable pressed at 1 s, released at 2.5 s while the tilt current
# ramps (the pile hangs still from the start, so the ramp begins about 2 s in), pressed again
# at 3.5 s and held. Checked: calibrate exits 0; the first ValveCmd after the release is zero
# and the one before it drove; every DaemonStatus says Commissioning; the report (swing.txt,
# swing.csv, swing.svg) is written; its period is within 0.5 % and its damping ratio within
# 25 % of the in-process `sheetpilerd calibrate swing --plant` run in the same boot (the
# bounds `tests/calibrate_live.rs` holds each fit to against the true swing).
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

DURATION_S=60

cat >"$SCENARIO_DIR/plant.toml" <<'TOML'
[initial]
boom_end_m = [5.5, 2.5]
theta_deg = 0.0
[soil]
ground_y_m = -2.8
TOML

cat >"$SCENARIO_DIR/operator.toml" <<'TOML'
neutral_band_pct = 2.0
[[steps]]
at_s = 0.0
feed_axis_pct = 0.0
boom_axis_pct = 0.0
enable = false
[[steps]]
at_s = 1.0
feed_axis_pct = 0.0
boom_axis_pct = 0.0
enable = true
[[steps]]
at_s = 2.5
feed_axis_pct = 0.0
boom_axis_pct = 0.0
enable = false
[[steps]]
at_s = 3.5
feed_axis_pct = 0.0
boom_axis_pct = 0.0
enable = true
TOML

live() {
    make_daemon_config
    # The in-process reference: the same test on the twin through the same node, lock-step.
    local rc=0
    timed reference "$SHEETPILERD" calibrate swing --plant --config "$DAEMON_CONFIG" \
        --report "$SCENARIO_DIR/reference" >"$SCENARIO_DIR/reference.log" 2>&1 || rc=$?
    ((rc == 0)) || fail "sheetpilerd calibrate swing --plant failed with status $rc (reference.log)"
    run_calibrate "$DURATION_S" swing --report "$SCENARIO_DIR/report"
}

judge() {
    judge_calibrate_released
    local f
    for f in swing.txt swing.csv swing.svg; do
        [[ -s "$SCENARIO_DIR/report/$f" ]] || fail "the report's $f was not written"
    done
    "$VCAN_PYTHON" - "$SCENARIO_DIR/report/swing.txt" "$SCENARIO_DIR/reference/swing.txt" <<'PY' || fail "the swing fit over vcan is not within 0.5 % (period) and 25 % (damping ratio) of the in-process run's (report/swing.txt, reference/swing.txt)"
import re, sys
def fit(path):
    text = open(path).read()
    period = re.search(r"period ([0-9.]+) s", text)
    zeta = re.search(r"damping ratio ([0-9.]+)", text)
    assert period and zeta, f"{path}: no period or damping ratio in {text!r}"
    return float(period.group(1)), float(zeta.group(1))
(p, z), (p_ref, z_ref) = fit(sys.argv[1]), fit(sys.argv[2])
dp, dz = abs(p / p_ref - 1.0), abs(z / z_ref - 1.0)
print(f"vcan: period {p} s, damping ratio {z}; in process: {p_ref} s, {z_ref}; off by {100 * dp:.2f} % and {100 * dz:.1f} %")
sys.exit(0 if dp <= 0.005 and dz <= 0.25 else 1)
PY
}
