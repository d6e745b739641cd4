# shellcheck shell=bash
# 06-deadline-load: the daemon on its timer (the installed config, trigger = "timer") beside
# a CPU hog (stress-ng, one worker per CPU), once with cycle.rt_priority = 40 (SCHED_FIFO
# control thread) and once with 0. The plant unit runs its realtime built-in stroke.
#
# Nothing about the cycle is asserted (see README: in the emulated VM the figures say
# nothing about a cab computer). Figures per run, in deadline.txt: cycles, overruns (a cycle more than
# overrun_threshold_ms late) and their rate, the worst lateness (the daemon's exit line),
# the ValveCmd period p50/p99/max from candump's kernel timestamps, and whether the
# supervisor raised cycle_overrun. See README.md for what they mean in an emulated VM.
# shellcheck source=vcan-tests/systemd/units.sh
source "$VCAN_TESTS_DIR/systemd/units.sh"
trap 'stop_units; pkill_hog; _vcan_cleanup' EXIT

RUN_S="${VCAN_DEADLINE_RUN_S:-20}"
pkill_hog() { [[ -z "${_VCAN_PIDS[hog]:-}" ]] || stop_bg hog; }

measure() { # measure LABEL RT_PRIORITY
    local label="$1" prio="$2" t0 pid cls restarts
    reset_units
    set_config rt_priority "$prio"
    t0="$(date '+%Y-%m-%d %H:%M:%S')"
    systemctl start "$PLANT_UNIT"
    systemctl start "$DAEMON_UNIT" || log "$label: systemctl start failed: $(prop "$DAEMON_UNIT" Result)"
    # The hog starts once the daemon runs: what is measured is its cycle, not its start.
    start_candump_filtered "$label" "$ID_VALVE_CMD:1FFFFFFF" -r "$VCAN_CANDUMP_RCVBUF_BYTES"
    start_bg hog stress-ng --cpu "$(nproc)" --timeout $((RUN_S + 30))s
    pid="$(main_pid "$DAEMON_UNIT")"
    # Under the hog the daemon may be between a watchdog kill and its restart: no process to
    # ask is an empty class (not checked below), not the end of the scenario.
    cls="$(ps -L -o cls=,comm= -p "$pid" 2>/dev/null | awk '$2 ~ /^sheetpiler-cycl/ { print $1 }' || true)"
    log "$label: control thread scheduling class $cls"
    sleep "$RUN_S"
    restarts="$(prop "$DAEMON_UNIT" NRestarts)"
    systemctl stop "$DAEMON_UNIT"
    stop_bg hog
    systemctl stop "$PLANT_UNIT"
    stop_candump "$label"
    journalctl --no-pager -b -u "$DAEMON_UNIT" --since "$t0" >"$SCENARIO_DIR/$label.journal" 2>&1 || true
    # The exit line's figures are structured journal fields (F_CYCLES, ...), not in its text.
    journalctl --no-pager -b -u "$DAEMON_UNIT" --since "$t0" -o json \
        MESSAGE="stopped; valves commanded to zero" >"$SCENARIO_DIR/$label.stopped.json" 2>&1 || true
    local line cycles overruns jitter fault
    line="$(tail -n1 "$SCENARIO_DIR/$label.stopped.json")"
    field() { sed -n "s/.*\"F_$1\":\"\([0-9]*\)\".*/\1/p" <<<"$line"; }
    cycles="$(field CYCLES)"
    overruns="$(field OVERRUNS)"
    jitter="$(field MAX_JITTER_US)"
    if grep -q 'cycle_overrun' "$SCENARIO_DIR/$label.journal"; then fault=yes; else fault=no; fi
    # The figures of the last daemon process (a watchdog kill leaves no exit line); the
    # ValveCmd periods are those of the whole run, restarts included (gaps show as max).
    awk '{ gsub(/[()]/, "", $1); if (NR > 1) printf "%.3f\n", ($1 - prev) * 1000; prev = $1 }' \
        "$(candump_log "$label")" | sort -n | awk -v label="$label" -v cycles="${cycles:-0}" \
        -v overruns="${overruns:-0}" -v jitter="${jitter:-0}" -v fault="$fault" -v cls="$cls" \
        -v restarts="$restarts" -v run_s="$RUN_S" '
        { d[++n] = $1; if ($1 > 15) late++ }
        END {
            printf "%s class=%s valvecmds=%d (%.0f/s) periods_over_15ms=%d (%.2f/s) period_ms_p50=%.2f p99=%.2f max=%.1f watchdog_restarts=%d last_process_cycles=%d overruns=%d max_lateness_ms=%.1f cycle_overrun_fault=%s\n",
                label, cls, n + 1, (n + 1) / run_s, late, late / run_s, d[int(n * 0.5) + 1],
                d[int(n * 0.99) + 1], d[n], restarts, cycles, overruns, jitter / 1000, fault
        }' >>"$SCENARIO_DIR/deadline.txt"
    tail -n1 "$SCENARIO_DIR/deadline.txt"
    # Reported, not asserted: in the emulated VM the guest's priorities do not decide who
    # runs (README). Asserted: the unit gave the control thread the class the config asks
    # for, when the process was still there to ask.
    [[ -z "$cls" ]] || assert_eq "$label: scheduling class of the control thread" "$3" "$cls"
}

command -v stress-ng >/dev/null || fail "stress-ng is not installed in the guest"
measure rt40 40 FF
measure normal 0 TS
