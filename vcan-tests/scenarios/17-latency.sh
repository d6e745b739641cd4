# shellcheck shell=bash
# 17-latency: the trigger -> ValveCmd latency of the daemon against a bare echo, in the same
# boot (issue 10, part 3).
#
# Two lock-step runs of the plant's built-in operator script, VCAN_LATENCY_DURATION_S of
# simulated time each (14 s in CI, 20 s for the benchmark; enable at 1 s, the feed lever from
# 8 s: the daemon aligns, then feeds from about 9.5 s):
#  1. against the daemon (`sheetpilerd run`, trigger sim-sync): each SimSync starts its
#     cycle (read -> supervise -> compute -> write) and is answered by its ValveCmd;
#  2. against `vcan_echo` (crates/bus/examples): answers each SimSync with a zero ValveCmd
#     through the same bus adapter and codec, and nothing else.
# The latency is SimSync -> ValveCmd by candump's receive stamps (the same socket, clock and
# kernel path for both). Checked: every cycle answered in both runs (at least 99 % in
# order); the daemon fed (DaemonStatus Mode = Feed); both figures written to latency.txt.
# The figures are a measurement, not a pass mark: in CI the binaries are the debug build and
# the VM emulates its CPU. The benchmark is `VCAN_PROFILE=release VCAN_LATENCY_DURATION_S=20
# vcan-tests/run --only latency` (README, "Latency over vcan").
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

DURATION_S="$VCAN_LATENCY_DURATION_S"

# The echo as cargo builds it (run copies it next to the binaries as vcan_echo).
vcan_echo() {
    if [[ -x "$VCAN_BIN_DIR/vcan_echo" ]]; then
        printf '%s\n' "$VCAN_BIN_DIR/vcan_echo"
    else
        printf '%s\n' "$VCAN_BIN_DIR/examples/vcan_echo"
    fi
}

live() {
    local echo_bin before
    echo_bin="$(vcan_echo)"
    [[ -x "$echo_bin" ]] || fail "no vcan_echo binary at $echo_bin (cargo build -p sheetpiler-bus --example vcan_echo)"
    make_daemon_config

    start_bus_log daemon
    start_daemon
    start_plant "$DURATION_S"
    timed daemon-run wait_bg plant "$VCAN_EXIT_TIMEOUT_S" || fail "the plant's run against the daemon failed"
    stop_daemon
    stop_candump daemon
    mv "$SCENARIO_DIR/plant.log" "$SCENARIO_DIR/plant-daemon.log"

    start_bus_log echo
    before="$(can_receiver_count)"
    start_bg echo "$echo_bin" "$VCAN_IFACE"
    wait_for_receivers $((before + 1))
    start_plant "$DURATION_S"
    timed echo-run wait_bg plant "$VCAN_EXIT_TIMEOUT_S" || fail "the plant's run against the echo failed"
    stop_bg echo
    stop_candump echo
    mv "$SCENARIO_DIR/plant.log" "$SCENARIO_DIR/plant-echo.log"
}

judge() {
    local failures=0
    check() { "$@" || failures=$((failures + 1)); }
    local name
    for name in daemon echo; do
        check assert_eq "cycles the plant advanced without a command ($name)" 0 \
            "$(sed -n 's/.*command_timeouts: \([0-9]*\).*/\1/p' "$SCENARIO_DIR/plant-$name.log" | tail -n1)"
    done
    analyze latency "$(candump_log daemon)" --label daemon --out "$SCENARIO_DIR/latency-daemon.txt" \
        + latency "$(candump_log echo)" --label echo --out "$SCENARIO_DIR/latency-echo.txt" \
        + count "$(candump_log daemon)" DaemonStatus Mode 2 --min 50 |
        tee "$SCENARIO_DIR/analysis.txt" ||
        check fail "$(tail -n1 "$SCENARIO_DIR/analysis.txt") (analysis.txt)"
    {
        printf 'profile %s\n' "${VCAN_PROFILE:-debug}"
        paste "$SCENARIO_DIR/latency-daemon.txt" "$SCENARIO_DIR/latency-echo.txt" 2>/dev/null |
            awk -F'\t' '{ split($1, a, " "); split($2, b, " "); print a[1], a[2], b[2] }'
    } >"$SCENARIO_DIR/latency.txt"
    log "latency (name daemon echo): $(tr '\n' ';' <"$SCENARIO_DIR/latency.txt")"
    ((failures == 0)) || fail "$failures checks failed (see above)"
}
