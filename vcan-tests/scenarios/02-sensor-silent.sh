# shellcheck shell=bash
# 02-sensor-silent: the arm stroke sensor falls silent mid-stroke (plant --fault-at
# "12:drop arm-stroke", in the Feed phase of the built-in script).
#
# Zero current (ValveCmd currents 0, channels disabled) within the sensor timeout
# (supervisor.sensor_timeout_periods cycles of config/sheetpilerd.toml) plus one cycle,
# counted in SimSync cycles from the cycle of the last ArmStroke frame; the first
# DaemonStatus.ActiveFault after it is ArmStrokeTimeout (code 12) and the next DM1 carries
# its SPN (520192 + 12). Zero current from then on (the fault latches).
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

FAULT_AT_S=12
ARM_STROKE_TIMEOUT=12
DURATION_S=15

live() {
    make_daemon_config
    start_bus_log bus
    start_daemon
    start_plant "$DURATION_S" "$VCAN_COMMAND_TIMEOUT_MS" --fault-at "$FAULT_AT_S:drop arm-stroke"
    timed stroke wait_bg plant "$VCAN_EXIT_TIMEOUT_S"
    wait_for_cycles $((DURATION_S * 100)) bus
    stop_daemon
    stop_candump bus
}

judge() {
    local timeout_periods
    timeout_periods="$(sed -n 's/^sensor_timeout_periods = \([0-9]*\).*/\1/p' "$DAEMON_CONFIG")"
    [[ -n "$timeout_periods" ]] || fail "no supervisor.sensor_timeout_periods in the config"
    assert_eq "cycles the plant advanced without a valve command" 0 "$(plant_command_timeouts)"
    analyze fault "$(candump_log bus)" --silent ArmStroke --code "$ARM_STROKE_TIMEOUT" \
        --max-cycles $((timeout_periods + 1)) | tee "$SCENARIO_DIR/fault.txt" ||
        fail "no zero current within $((timeout_periods + 1)) cycles of the last ArmStroke frame, or the fault not named (fault.txt)"
}
