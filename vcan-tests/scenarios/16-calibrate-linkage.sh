# shellcheck shell=bash
# 16-calibrate-linkage: `sheetpilerd calibrate linkage --joints tilt` (the live, hold-to-run
# sweep and its pin fit) against the plant, whose tilt cylinder's pins lie off the drawing
# (A moved by [+12, -9] mm, B by [-10, +8] mm; the daemon's configuration has the drawing's),
# with the technician letting go of enable mid sweep once.
#
# The plant starts in the linkage posture (boom end at A, the pile hanging plumb, its toe 4 m
# above the ground: [initial] and [soil] below). Operator script: enable pressed at 1 s,
# released at 8 s while the tilt is swept, pressed again at 9 s and held. Checked: calibrate
# exits 0; the first ValveCmd after the release is zero and the one before it drove; every
# DaemonStatus says Commissioning; the overlay's [linkage.tilt] pins are within 5 mm of the
# plant's in what the sensors can see (the plant's triangle turned nearest the drawing, as
# the fit reports it), and no other joint is in it; the report's CSV and SVG are written.
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

DURATION_S=90

cat >"$SCENARIO_DIR/plant.toml" <<'TOML'
[initial]
boom_end_m = [5.5, 2.5]
theta_deg = 0.0
[soil]
ground_y_m = -6.3
[cylinders.tilt]
count = 1
bore_m = 0.115
rod_m = 0.08
retracted_length_m = 1.5
stroke_m = 1.07
dead_volume_m3 = 1.5e-3
internal_leakage_m3_per_s_pa = 1.0e-13
friction_n_s_per_m = 1.0e4
pin_a_m = [-1.988, 0.341]
pin_b_m = [0.472963, 0.13741]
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
at_s = 8.0
feed_axis_pct = 0.0
boom_axis_pct = 0.0
enable = false
[[steps]]
at_s = 9.0
feed_axis_pct = 0.0
boom_axis_pct = 0.0
enable = true
TOML

live() {
    make_daemon_config
    run_calibrate "$DURATION_S" linkage --joints tilt --out "$SCENARIO_DIR/calibration.toml" \
        --report "$SCENARIO_DIR/report"
}

judge() {
    judge_calibrate_released
    [[ -s "$SCENARIO_DIR/report/linkage-samples.csv" && -s "$SCENARIO_DIR/report/linkage.svg" ]] ||
        fail "the report (linkage-samples.csv, linkage.svg) was not written"
    "$VCAN_PYTHON" - "$SCENARIO_DIR/calibration.toml" <<'PY' || fail "the overlay's tilt pins are not within 5 mm of the plant's (calibration.toml)"
import cmath, math, sys, tomllib
with open(sys.argv[1], "rb") as f:
    linkage = tomllib.load(f)["linkage"]
assert set(linkage) == {"tilt"}, f"joints in the overlay: {sorted(linkage)}"
drawing_a, drawing_b = complex(-2.0, 0.35), complex(0.48296291314453416, 0.12940952255126037)
true_a, true_b = complex(-1.988, 0.341), complex(0.472963, 0.13741)
# The plant's triangle turned nearest the drawing (sheetpiler_core::linkage::equivalent_pins_m).
s1, r2 = abs(true_a), abs(true_b)
gamma = cmath.phase(true_a) - cmath.phase(true_b)
c = s1 * cmath.exp(1j * gamma) * drawing_a.conjugate() + r2 * drawing_b.conjugate()
alpha = -cmath.phase(c)
seen_a, seen_b = s1 * cmath.exp(1j * (alpha + gamma)), r2 * cmath.exp(1j * alpha)
tilt = linkage["tilt"]
got_a, got_b = complex(*tilt["pin_a_m"]), complex(*tilt["pin_b_m"])
ea, eb = abs(got_a - seen_a) * 1e3, abs(got_b - seen_b) * 1e3
print(f"tilt pin A {got_a} (plant, as seen: {seen_a}): {ea:.2f} mm; pin B {got_b} ({seen_b}): {eb:.2f} mm")
print(f"residual RMS {tilt['rms_residual_mm']:.3f} mm over {tilt['samples']} samples, swept {tilt['swept_deg']}")
sys.exit(0 if ea <= 5.0 and eb <= 5.0 else 1)
PY
}
