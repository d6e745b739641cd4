# shellcheck shell=bash
# 04-enable-released: the operator lets go of the enable button mid-feed.
#
# Operator script: the built-in stroke, but enable released at 12 s with the feed lever
# still at 50 %. The first ValveCmd after the first Joystick frame with Button1 released
# must be zero (currents 0, channels disabled), and the valves must have been driven in the
# ValveCmd before it (otherwise the check says nothing).
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

DURATION_S=13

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
at_s = 4.0
feed_axis_pct = 50.0
boom_axis_pct = 0.0
enable = true
[[steps]]
at_s = 12.0
feed_axis_pct = 50.0
boom_axis_pct = 0.0
enable = false
TOML

live() {
    make_daemon_config
    start_bus_log bus
    start_daemon
    start_plant "$DURATION_S" "$VCAN_COMMAND_TIMEOUT_MS" --script "$SCENARIO_DIR/operator.toml"
    timed stroke wait_bg plant "$VCAN_EXIT_TIMEOUT_S"
    wait_for_cycles $((DURATION_S * 100)) bus
    stop_daemon
    stop_candump bus
}

judge() {
    assert_eq "cycles the plant advanced without a valve command" 0 "$(plant_command_timeouts)"
    analyze first-zero-after-release "$(candump_log bus)" | tee "$SCENARIO_DIR/release.txt" ||
        fail "the first ValveCmd after enable was released is not zero, or nothing was driven before (release.txt)"
}
