# shellcheck shell=bash
# 12-bus-off: the CAN controller reports bus-off mid-feed, as a kernel error frame.
#
# vcan carries error frames: a raw socket may write a frame whose can_id has CAN_ERR_FLAG,
# and vcan loops it back to every socket whose error mask matches (the daemon opens every
# class). cansend writes one from an 8-digit identifier with CAN_ERR_FLAG set:
# 20000040 = CAN_ERR_FLAG | CAN_ERR_BUSOFF (linux/can/error.h). What vcan cannot do is make
# the kernel itself go bus-off or error-passive: there is no controller; the state changes
# the daemon reads are the ones the frame reports (the cargo tests cover every class with the
# in-memory bus and the kernel's layout).
#
# The frame must end in bus_off (code 35) in DaemonStatus and DM1 with zero current within
# MAX_DETECT_CYCLES of the SimSync after which it was sent, and the daemon's log must say that
# the CAN state changed.
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

FAULT_AT_CYCLE=1200
# The fault, the bound and one second more.
DURATION_S=14
BUS_OFF=35
MAX_DETECT_CYCLES=100
BUS_OFF_ERROR_FRAME=20000040#0000000000000000

live() {
    make_daemon_config
    start_bus_log bus
    start_sync_watch
    start_daemon
    start_plant "$DURATION_S" "$VCAN_COMMAND_TIMEOUT_MS"
    wait_for_cycle "$FAULT_AT_CYCLE"
    cansend "$VCAN_IFACE" "$BUS_OFF_ERROR_FRAME"
    log "sent the bus-off error frame $BUS_OFF_ERROR_FRAME"
    timed stroke wait_bg plant "$VCAN_EXIT_TIMEOUT_S"
    wait_for_cycles $((DURATION_S * 100)) bus
    stop_daemon
    stop_candump sync
    stop_candump bus
}

judge() {
    analyze fault "$(candump_log bus)" --from-cycle "$FAULT_AT_CYCLE" --code "$BUS_OFF" \
        --max-cycles "$MAX_DETECT_CYCLES" |
        tee "$SCENARIO_DIR/fault.txt" ||
        fail "the bus-off error frame was not caught as bus_off with zero current (fault.txt)"
    grep -q "CAN controller state changed" "$SCENARIO_DIR/daemon.log" ||
        fail "the daemon's log does not report the CAN state change (daemon.log)"
}
