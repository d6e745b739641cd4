# shellcheck shell=bash
# 18-pressure-silent: with the pressure feedback on, the pressure input module falls silent
# mid-stroke (plant --fault-at "12:pressure silent").
#
# The daemon uses the chamber pressures in its control law only where
# [controller.pressure_feedback] has a gain, and then judges their frame like a sensor's:
# zero current (ValveCmd currents 0) within sensor_timeout_periods x pressure_period_ms
# (in 10 ms SimSync cycles) plus one cycle, counted from the cycle of the last
# CylinderPressures frame; the first DaemonStatus.ActiveFault after it is PressureInvalid
# (code 39) and the next DM1 carries its SPN (520192 + 39). Zero current from then on.
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

FAULT_AT_S=12
PRESSURE_INVALID=39
DURATION_S=15
# The setting measured on the robustness matrix (docs/robustness.md, "Pressure feedback").
BOOM_GAIN=0.3
ARM_GAIN=0.5

live() {
    make_daemon_config
    sed -i -e "s/^boom_per_100bar = .*/boom_per_100bar = $BOOM_GAIN/" \
        -e "s/^arm_per_100bar = .*/arm_per_100bar = $ARM_GAIN/" "$DAEMON_CONFIG"
    grep -qx "boom_per_100bar = $BOOM_GAIN" "$DAEMON_CONFIG" &&
        grep -qx "arm_per_100bar = $ARM_GAIN" "$DAEMON_CONFIG" ||
        fail "no boom_per_100bar / arm_per_100bar lines in config/sheetpilerd.toml to switch on"
    start_bus_log bus
    start_daemon
    start_plant "$DURATION_S" "$VCAN_COMMAND_TIMEOUT_MS" --fault-at "$FAULT_AT_S:pressure silent"
    timed stroke wait_bg plant "$VCAN_EXIT_TIMEOUT_S"
    wait_for_cycles $((DURATION_S * 100)) bus
    stop_daemon
    stop_candump bus
}

judge() {
    local timeout_periods period_ms
    timeout_periods="$(sed -n 's/^sensor_timeout_periods = \([0-9]*\).*/\1/p' "$DAEMON_CONFIG")"
    period_ms="$(sed -n 's/^pressure_period_ms = \([0-9]*\).*/\1/p' "$DAEMON_CONFIG")"
    [[ -n "$timeout_periods" && -n "$period_ms" ]] ||
        fail "no supervisor.sensor_timeout_periods or pressure_period_ms in the config"
    local max_cycles=$((timeout_periods * period_ms / 10 + 1))
    assert_eq "cycles the plant advanced without a valve command" 0 "$(plant_command_timeouts)"
    analyze fault "$(candump_log bus)" --silent CylinderPressures --code "$PRESSURE_INVALID" \
        --max-cycles "$max_cycles" | tee "$SCENARIO_DIR/fault.txt" ||
        fail "no zero current within $max_cycles cycles of the last CylinderPressures frame, or the fault not named (fault.txt)"
}
