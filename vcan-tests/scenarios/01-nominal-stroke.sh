# shellcheck shell=bash
# 01-nominal-stroke: engage, align, feed 2 m, release; daemon and plant as two processes.
#
# The plant's built-in operator script (enable at 1 s, feed lever 52.5 % = 3 m/min from 8 s
# to 52 s, release at 53 s), 55 s of simulated time in lock-step. Checks:
# - every SimSync cycle is answered by exactly one ValveCmd, and the plant never advanced
#   without one (a timeout would make the run depend on the machine's speed);
# - tracking within the issue's bounds over the Feed phase (the daemon's mode from its
#   DaemonStatus frames), judged on the plant's true state (trace.csv) by analyze.py;
# - the ValveCmd frames are byte-identical, cycle by cycle, to those of the in-process
#   `sheetpilerd simulate` with the same seed and duration (the reference run, see
#   use_reference). Both runs end with one safe-state frame after the last cycle (vcan: the
#   daemon's answer to SIGTERM; simulate: the daemon's stop at the end of the run): it is
#   checked apart (zero, counter advanced);
# - trace.csv of both runs is identical.
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

live() {
    make_daemon_config
    use_reference
    start_bus_log bus
    start_daemon
    start_plant "$NOMINAL_DURATION_S"
    timed stroke wait_bg plant "$VCAN_EXIT_TIMEOUT_S"
    cycles=$((NOMINAL_DURATION_S * 100))
    # The last cycle's ValveCmd, then the safe-state frame after SIGTERM.
    wait_for_cycles "$cycles" bus
    stop_daemon
    wait_for_logged 0CFF20A0 "$VCAN_FRAME_TIMEOUT_S" bus $((cycles - CLAIM_CYCLES + 1))
    stop_candump bus
    keep cycles REFERENCE
}

judge() {
    local failures=0
    check() { "$@" || failures=$((failures + 1)); }
    check assert_eq "cycles the plant advanced without a valve command" 0 "$(plant_command_timeouts)"
    check assert_eq "valve commands the plant obeyed (one per cycle after the address claim)" \
        $((cycles - CLAIM_CYCLES)) "$(plant_commands_accepted)"
    check assert_eq "SimSync frames logged ($NOMINAL_DURATION_S s at 10 ms)" "$cycles" "$(count_frames bus 08FF50FA)"
    # One analyze run for all checks.
    analyze cycles --trailing 1 "$(candump_log bus)" \
        + cycles --trailing 1 "$REFERENCE/frames.log" \
        + tracking "$(candump_log bus)" "$SCENARIO_DIR/trace.csv" "$DAEMON_CONFIG" \
        + valvecmds "$(candump_log bus)" --out "$SCENARIO_DIR/valvecmd-vcan.txt" \
        + valvecmds "$REFERENCE/frames.log" --out "$SCENARIO_DIR/valvecmd-simulate.txt" |
        tee "$SCENARIO_DIR/analysis.txt" ||
        check fail "$(tail -n1 "$SCENARIO_DIR/analysis.txt") (a cycle without exactly one ValveCmd, a bad safe-state frame, or the tracking bounds missed: analysis.txt)"
    local n_vcan n_sim
    n_vcan="$(wc -l <"$SCENARIO_DIR/valvecmd-vcan.txt")"
    n_sim="$(wc -l <"$SCENARIO_DIR/valvecmd-simulate.txt")"
    check assert_eq "ValveCmd frames, vcan vs simulate (both: one per cycle + one safe-state)" "$n_sim" "$n_vcan"
    # Cycle by cycle: the frames answering the SimSync cycles (all but the safe-state frame).
    check same_valvecmds $((cycles - CLAIM_CYCLES)) "ValveCmd frames differ from simulate's"
    log "safe-state frame: vcan (SIGTERM) $(tail -n1 "$SCENARIO_DIR/valvecmd-vcan.txt"), simulate (end of run) $(tail -n1 "$SCENARIO_DIR/valvecmd-simulate.txt")"

    check same_trace "$REFERENCE/trace.csv"
    ((failures == 0)) || fail "$failures checks failed (see above)"
}
