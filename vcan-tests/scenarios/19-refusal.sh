# shellcheck shell=bash
# 19-refusal: the pile meets a boulder the machine cannot push through.
#
# The plant's soil is x7.5 over 0.3 m from 1.2 m below the surface (a [[soil.layers]] band in
# the plant config); the README stroke's toe, 0.3 m in the ground at the start, reaches it
# about 0.9 m into the stroke. The daemon's [controller.feed.refusal] must see the pile stop
# following the feed and say so on the bus: DaemonDiag.FeedWithheldReason = 6 (Refusal),
# DaemonStatus.FeedRate 0 from the first such DaemonDiag on (the boom and arm stop pushing),
# the valves still driven then (the loops hold the pile), and, with the lever held, fault 45
# feed_withheld within supervisor.feed_withheld_timeout_s: zero current, its DM1.
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

DURATION_S=36
REFUSAL=6
FEED_WITHHELD=45
PLANT_CONFIG="$SCENARIO_DIR/plant.toml"

live() {
    make_daemon_config
    grep -q '^\[controller.feed.refusal\]' "$DAEMON_CONFIG" ||
        fail "no [controller.feed.refusal] table in config/sheetpilerd.toml"
    awk '{ print } /^lateral_segments = / {
        print "[[soil.layers]]"; print "from_depth_m = 1.2"; print "to_depth_m = 1.5"; print "factor = 7.5"
    }' "$VCAN_REPO/config/plant.toml" >"$PLANT_CONFIG"
    grep -qx 'factor = 7.5' "$PLANT_CONFIG" ||
        fail "no 'lateral_segments = ' line in config/plant.toml to put the boulder after"
    start_bus_log bus
    start_daemon
    start_plant "$DURATION_S" "$VCAN_COMMAND_TIMEOUT_MS" --config "$PLANT_CONFIG"
    timed stroke wait_bg plant "$VCAN_EXIT_TIMEOUT_S"
    wait_for_cycles $((DURATION_S * 100)) bus
    stop_daemon
    stop_candump bus
}

judge() {
    local timeout_s max_cycles events refused_at fed_after
    timeout_s="$(sed -n 's/^feed_withheld_timeout_s = \([0-9.]*\).*/\1/p' "$DAEMON_CONFIG")"
    [[ -n "$timeout_s" ]] || fail "no supervisor.feed_withheld_timeout_s in the config"
    # The withheld time in 10 ms cycles, plus DaemonDiag's 100 ms period.
    max_cycles="$(awk -v t="$timeout_s" 'BEGIN { printf "%d", t * 100 + 10 }')"
    assert_eq "cycles the plant advanced without a valve command" 0 "$(plant_command_timeouts)"
    events="$SCENARIO_DIR/events.txt"
    analyze events "$(candump_log bus)" DaemonDiag DaemonStatus >"$events" ||
        fail "could not decode DaemonDiag and DaemonStatus (events.txt)"
    refused_at="$(awk -v r="FeedWithheldReason=$REFUSAL" '$2 == "DaemonDiag" {
        for (i = 3; i <= NF; i++) if ($i == r) { print $1; exit } }' "$events")"
    [[ -n "$refused_at" ]] || fail "no DaemonDiag with FeedWithheldReason = $REFUSAL (refusal): events.txt"
    log "ok: refusal said on the bus in cycle $refused_at"
    # No feed from the refusal to the fault.
    fed_after="$(awk -v c="$refused_at" '$2 == "DaemonStatus" && $1 >= c {
        fault = 0; rate = ""
        for (i = 3; i <= NF; i++) {
            if ($i ~ /^ActiveFault=/) fault = substr($i, 13) + 0
            if ($i ~ /^FeedRate=/) rate = substr($i, 10) + 0
        }
        if (fault != 0) exit
        if (rate != 0) { print $1 " FeedRate=" rate; exit } }' "$events")"
    assert_eq "DaemonStatus with a feed rate after the refusal, before the fault" "" "$fed_after"
    analyze fault "$(candump_log bus)" --from-cycle "$refused_at" --code "$FEED_WITHHELD" \
        --max-cycles "$max_cycles" | tee "$SCENARIO_DIR/fault.txt" ||
        fail "no fault $FEED_WITHHELD with zero current within $max_cycles cycles of the refusal (fault.txt)"
}
