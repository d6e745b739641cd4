# shellcheck shell=bash
# 05-daemon-killed: the daemon dies (SIGKILL) mid-stroke, so no safe-state frame is sent.
#
# The plant's valve driver must time out after 50 ms of simulated time (5 cycles) without a
# valve command and zero its outputs: ValveStatus measured currents 0, DriverState Timeout,
# ReasonCode CommandTimeout, within 5 + 1 cycles of the cycle of the last ValveCmd; and the
# plant keeps running to the end of its duration (exit 0, every trace row written).
# The plant is stopped (SIGSTOP) while the daemon is killed, so that the kill falls in the
# Feed phase however far the logs lag; without the daemon each remaining cycle waits the
# plant's command timeout, hence VCAN_DEAD_COMMAND_TIMEOUT_MS and a short remainder.
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

KILL_CYCLE=1200
# One simulated second after the kill: 100 cycles of VCAN_DEAD_COMMAND_TIMEOUT_MS each.
DURATION_S=13
DRIVER_TIMEOUT_CYCLES=5

live() {
    make_daemon_config
    start_bus_log bus
    start_sync_watch
    start_daemon
    start_plant "$DURATION_S" "$VCAN_DEAD_COMMAND_TIMEOUT_MS"
    wait_for_cycle "$KILL_CYCLE"
    kill -STOP "$(bg_pid plant)"
    kill -KILL "$(bg_pid daemon)"
    wait_bg daemon "$VCAN_READY_TIMEOUT_S" || true
    kill -CONT "$(bg_pid plant)"
    log "daemon killed while the plant was stopped"
    timed stroke wait_bg plant "$VCAN_EXIT_TIMEOUT_S" || fail "the plant did not run to its end after the daemon died"
    wait_for_logged "$(sim_sync_frame $((DURATION_S * 100 - 1)))" "$VCAN_FRAME_TIMEOUT_S" bus
    stop_candump sync
    stop_candump bus
}

judge() {
    assert_eq "trace rows (header + one per 10 ms)" $((DURATION_S * 100 + 1)) "$(wc -l <"$SCENARIO_DIR/trace.csv")"
    assert_ge "cycles the plant advanced without a valve command" "$(plant_command_timeouts)" 1
    analyze driver-timeout "$(candump_log bus)" --max-cycles $((DRIVER_TIMEOUT_CYCLES + 1)) |
        tee "$SCENARIO_DIR/driver.txt" ||
        fail "the valve driver did not zero its outputs with CommandTimeout in time (driver.txt)"
}
