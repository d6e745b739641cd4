# shellcheck shell=bash
# 15-calibrate-valves: `sheetpilerd calibrate valves` (the live, hold-to-run procedure)
# against the plant, the boom valve in both directions, with the technician letting go of
# enable mid step once.
#
# The plant's boom valve starts flowing at 300 mA in both directions (valve_trim
# deadband_scale 0.75 of its 400 mA), which the daemon's configuration does not know (its
# data sheet says 400 mA). Operator script: enable pressed at 1 s, released at 6 s while
# boom extend holds a step, pressed again at 7 s and held. Checked: the first ValveCmd after
# the release is zero and the one before it drove the boom; DaemonStatus says Commissioning;
# calibrate exits 0 and its overlay has both boom start currents within 10 mA of 300 mA, and
# both boom flow gains (from the plant's CylinderPressures frames: the configuration sets
# [commissioning] supply_bar) within 3 % of the plant's 90 L/min over 1200 - 300 mA, 0.1 L/min
# per mA.
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

DURATION_S=60

cat >"$SCENARIO_DIR/plant.toml" <<'TOML'
[[valve_trim]]
deadband_scale = [0.75, 0.75]
[[valve_trim]]
[[valve_trim]]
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
at_s = 6.0
feed_axis_pct = 0.0
boom_axis_pct = 0.0
enable = false
[[steps]]
at_s = 7.0
feed_axis_pct = 0.0
boom_axis_pct = 0.0
enable = true
TOML

live() {
    make_daemon_config
    run_calibrate "$DURATION_S" valves --valves boom --out "$SCENARIO_DIR/calibration.toml"
}

judge() {
    judge_calibrate_released
    "$VCAN_PYTHON" - "$SCENARIO_DIR/calibration.toml" <<'PY' || fail "the overlay's boom start currents are not within 10 mA of 300 mA, or its flow gains not within 3 % of 0.1 L/min per mA (calibration.toml)"
import sys, tomllib
with open(sys.argv[1], "rb") as f:
    boom = tomllib.load(f)["valves"]["boom"]
ok = True
for direction in ("extend", "retract"):
    got = boom[direction]["start_current_ma"]
    print(f"boom {direction}: {got} mA (plant 300 mA)")
    ok &= abs(got - 300.0) <= 10.0
    flow = boom[direction].get("flow_gain_l_per_min_per_ma")
    print(f"boom {direction}: flow gain {flow} L/min per mA (plant 0.1)")
    ok &= flow is not None and abs(flow / 0.1 - 1.0) <= 0.03
sys.exit(0 if ok else 1)
PY
}
