# shellcheck shell=bash
# 03-sensor-frozen: the boom inclinometer freezes mid-feed (value constant, counter still
# running: plant --fault-at "12:freeze boom-incl counter-running").
#
# Nothing but the cross-check of the inclinometer angle against the stroke-derived angle
# can see this fault: it must end in BoomPlausibility (code 25) in DaemonStatus and DM1, and
# zero current. How long it takes depends on how fast the boom moves away from the frozen
# angle (supervisor.plausibility_tolerance_rad, _persistence_cycles): the delay in cycles is
# reported in fault.txt and bounded by MAX_DETECT_CYCLES (2.5 s: the reference run took 176
# cycles; the bound leaves room for seed-to-seed boom speed), and the stroke must not end
# before it (DURATION_S: the fault, the bound and one second).
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

FAULT_AT_S=12
# Fault plus the bound plus 1 s: the stroke must not end before the bound.
DURATION_S=16
BOOM_PLAUSIBILITY=25
MAX_DETECT_CYCLES=250

live() {
    make_daemon_config
    start_bus_log bus
    start_daemon
    start_plant "$DURATION_S" "$VCAN_COMMAND_TIMEOUT_MS" --fault-at "$FAULT_AT_S:freeze boom-incl counter-running"
    timed stroke wait_bg plant "$VCAN_EXIT_TIMEOUT_S"
    wait_for_cycles $((DURATION_S * 100)) bus
    stop_daemon
    stop_candump bus
}

judge() {
    assert_eq "cycles the plant advanced without a valve command" 0 "$(plant_command_timeouts)"
    analyze fault "$(candump_log bus)" --from-cycle $((FAULT_AT_S * 100)) --code "$BOOM_PLAUSIBILITY" \
        --max-cycles "$MAX_DETECT_CYCLES" |
        tee "$SCENARIO_DIR/fault.txt" ||
        fail "the frozen boom inclinometer was not caught as BoomPlausibility with zero current (fault.txt)"
}
