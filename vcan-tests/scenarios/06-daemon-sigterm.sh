# shellcheck shell=bash
# 06-daemon-sigterm: the daemon is stopped (SIGTERM) mid-stroke.
#
# It exits 0, and the last frame it sends (source address 0xA0) is a ValveCmd with zero
# currents, channels disabled, and the rolling counter advanced by one from the ValveCmd
# before it; the valves were driven before. The plant is stopped (SIGSTOP) meanwhile, so the
# stop falls in the Feed phase however far the logs lag.
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

STOP_CYCLE=1200
DURATION_S=13

live() {
    make_daemon_config
    start_bus_log bus
    start_sync_watch
    start_daemon
    start_plant "$DURATION_S" "$VCAN_DEAD_COMMAND_TIMEOUT_MS"
    wait_for_cycle "$STOP_CYCLE"
    kill -STOP "$(bg_pid plant)"
    stop_daemon
    kill -CONT "$(bg_pid plant)"
    timed stroke wait_bg plant "$VCAN_EXIT_TIMEOUT_S" || fail "the plant did not run to its end"
    wait_for_logged "$(sim_sync_frame $((DURATION_S * 100 - 1)))" "$VCAN_FRAME_TIMEOUT_S" bus
    stop_candump sync
    stop_candump bus
}

judge() {
    grep -q 'stopped; valves commanded to zero' "$SCENARIO_DIR/daemon.log" ||
        fail "the daemon's log has no 'stopped; valves commanded to zero' line"
    analyze last-from "$(candump_log bus)" --source A0 | tee "$SCENARIO_DIR/last-frame.txt" ||
        fail "the daemon's last frame is not a zero ValveCmd with the counter advanced (last-frame.txt)"
}
