# shellcheck shell=bash
# 14-axiomatic-valve-driver: the nominal stroke through the off-the-shelf valve driver
# profile `axiomatic-propb` (an Axiomatic current driver in its Proprietary B command scheme;
# dbc/sheetpiler.dbc, AxValveCmd* and AxValveFb*), daemon and plant as two processes.
#
# Both configs switch profile: the daemon's bus.valve_driver_profile (with
# supervisor.valve_status_period_ms = 1000, the feedback's period), the plant's
# driver.profile. The plant's built-in operator script, 55 s in lock-step, as 01. Checks:
# - no ValveCmd (0x0CFF20A0) and no ValveStatus (0x0CFF2180) on the bus: the profile's frames
#   replace them;
# - per lock-step cycle after the address claim one AxValveCmd per section (0x0CFF08A0,
#   0x0CFF09A0, 0x0CFF0AA0), plus one safe-state round at SIGTERM; the plant obeyed the
#   tilt's (the last of a cycle) in every cycle and never advanced without it;
# - each of the six outputs reported its setpoint once per simulated second (0x18FF1880 ..
#   0x18FF1D80, from the valve driver 0x80);
# - tracking within the issue's bounds over the Feed phase, judged on the plant's true state;
# - the AxValveCmd frames are byte-identical, cycle by cycle, to those of the in-process
#   `sheetpilerd simulate` with the same two configs and seed, and trace.csv is identical.
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

PLANT_CONFIG="$SCENARIO_DIR/plant.toml"
AX_COMMANDS=(0CFF08A0 0CFF09A0 0CFF0AA0)
AX_FEEDBACKS=(18FF1880 18FF1980 18FF1A80 18FF1B80 18FF1C80 18FF1D80)

# ax_commands LOG OUT: the AxValveCmd frames of a candump -L log, in order, ID#DATA a line.
ax_commands() {
    awk '{ f = toupper($3); id = f; sub(/#.*/, "", id) }
         id == "0CFF08A0" || id == "0CFF09A0" || id == "0CFF0AA0" { print f }' "$1" >"$2"
}

live() {
    make_daemon_config
    sed -i -e 's/^valve_driver_profile = "valvecmd"/valve_driver_profile = "axiomatic-propb"/' \
        -e 's/^valve_status_period_ms = 10$/valve_status_period_ms = 1000/' "$DAEMON_CONFIG"
    grep -qx 'valve_driver_profile = "axiomatic-propb"' "$DAEMON_CONFIG" ||
        fail "no 'valve_driver_profile = \"valvecmd\"' line in config/sheetpilerd.toml to switch"
    grep -qx 'valve_status_period_ms = 1000' "$DAEMON_CONFIG" ||
        fail "no 'valve_status_period_ms = 10' line in config/sheetpilerd.toml to switch"
    sed -e 's/^profile = "valvecmd"/profile = "axiomatic-propb"/' \
        "$VCAN_REPO/config/plant.toml" >"$PLANT_CONFIG"
    grep -qx 'profile = "axiomatic-propb"' "$PLANT_CONFIG" ||
        fail "no 'profile = \"valvecmd\"' line in config/plant.toml to switch"
    "$SHEETPILERD" check-config --config "$DAEMON_CONFIG" >"$SCENARIO_DIR/check-config.log" 2>&1 ||
        fail "the axiomatic-propb daemon config is refused (check-config.log)"

    # The in-process reference with the same two configs and seed.
    mkdir -p "$SCENARIO_DIR/simulate"
    local rc=0
    timed simulate "$SHEETPILERD" simulate --config "$DAEMON_CONFIG" --plant-config "$PLANT_CONFIG" \
        --out "$SCENARIO_DIR/simulate" --seed "$VCAN_SEED" >"$SCENARIO_DIR/simulate.log" 2>&1 || rc=$?
    log "sheetpilerd simulate exited with status $rc (1 = its tracking bounds missed)"
    ((rc == 0 || rc == 1)) || fail "sheetpilerd simulate failed with status $rc (simulate.log)"

    start_bus_log bus
    start_daemon
    start_plant "$NOMINAL_DURATION_S" "$VCAN_COMMAND_TIMEOUT_MS" --config "$PLANT_CONFIG"
    timed stroke wait_bg plant "$VCAN_EXIT_TIMEOUT_S"
    cycles=$((NOMINAL_DURATION_S * 100))
    # The last cycle's tilt command, then the safe-state round after SIGTERM.
    wait_for_logged 0CFF0AA0 "$VCAN_FRAME_TIMEOUT_S" bus $((cycles - CLAIM_CYCLES))
    stop_daemon
    wait_for_logged 0CFF0AA0 "$VCAN_FRAME_TIMEOUT_S" bus $((cycles - CLAIM_CYCLES + 1))
    stop_candump bus
    keep cycles
}

judge() {
    local failures=0 id n
    check() { "$@" || failures=$((failures + 1)); }
    check assert_eq "cycles the plant advanced without a valve command" 0 "$(plant_command_timeouts)"
    check assert_eq "cycles whose three section commands the plant obeyed (after the address claim)" \
        $((cycles - CLAIM_CYCLES)) "$(plant_commands_accepted)"
    check assert_eq "ValveCmd frames in the axiomatic-propb profile" 0 "$(count_frames bus 0CFF20A0)"
    check assert_eq "ValveStatus frames in the axiomatic-propb profile" 0 "$(count_frames bus 0CFF2180)"
    for id in "${AX_COMMANDS[@]}"; do
        check assert_eq "$id frames (one per cycle after the claim + the safe-state round)" \
            $((cycles - CLAIM_CYCLES + 1)) "$(count_frames bus "$id")"
    done
    for id in "${AX_FEEDBACKS[@]}"; do
        n="$(count_frames bus "$id")"
        # One per simulated second from t = 0: 55 or 56 in 55 s (the last round may land
        # before the plant stops).
        check assert_ge "$id output feedbacks (one per simulated second)" "$n" "$NOMINAL_DURATION_S"
        check assert_le "$id output feedbacks (one per simulated second)" "$n" $((NOMINAL_DURATION_S + 1))
    done
    # A safe-state round: the three sections zero and off.
    ax_commands "$(candump_log bus)" "$SCENARIO_DIR/axcmd-vcan.txt"
    ax_commands "$SCENARIO_DIR/simulate/frames.log" "$SCENARIO_DIR/axcmd-simulate.txt"
    check assert_eq "the safe-state round at SIGTERM (zero, outputs off)" \
        "0CFF08A0#0C0000000000FFFF 0CFF09A0#0C0000000000FFFF 0CFF0AA0#0C0000000000FFFF" \
        "$(tail -n3 "$SCENARIO_DIR/axcmd-vcan.txt" | tr '\n' ' ' | sed 's/ $//')"
    analyze tracking "$(candump_log bus)" "$SCENARIO_DIR/trace.csv" "$DAEMON_CONFIG" |
        tee "$SCENARIO_DIR/analysis.txt" ||
        check fail "$(tail -n1 "$SCENARIO_DIR/analysis.txt") (the tracking bounds missed: analysis.txt)"
    n=$((3 * (cycles - CLAIM_CYCLES)))
    if cmp -s <(head -n "$n" "$SCENARIO_DIR/axcmd-simulate.txt") <(head -n "$n" "$SCENARIO_DIR/axcmd-vcan.txt"); then
        log "ok: the $n AxValveCmd frames of the cycles are byte-identical to simulate's"
    else
        diff <(head -n "$n" "$SCENARIO_DIR/axcmd-simulate.txt" | nl) \
            <(head -n "$n" "$SCENARIO_DIR/axcmd-vcan.txt" | nl) | head -10 >&2 || true
        check fail "AxValveCmd frames differ from simulate's (diff above: < simulate, > vcan)"
    fi
    check same_trace "$SCENARIO_DIR/simulate/trace.csv"
    ((failures == 0)) || fail "$failures checks failed (see above)"
}
