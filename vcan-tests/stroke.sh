# shellcheck shell=bash
# Helpers for the scenarios that run the daemon and the plant (sourced by them after lib.sh).
#
# The daemon (`sheetpilerd run`) and the plant (`sheetpiler-plant`) run as two processes,
# each with its own CAN socket on VCAN_IFACE, in lock-step: the plant sends its sensor
# frames and SimSync, the daemon runs one cycle per SimSync and answers with ValveCmd, and
# only then does the plant advance 10 ms of simulated time. What they exchange therefore
# depends on the inputs alone, not on the speed of the (emulated) machine.
#
# The daemon's configuration is config/sheetpilerd.toml with two lines changed by sed
# (trigger sim-sync, the interface), so no second copy of the configuration exists.
#
# Analysis is done by analyze.py (cantools and the project's DBC).

SHEETPILERD="$VCAN_BIN_DIR/sheetpilerd"
SHEETPILER_PLANT="$VCAN_BIN_DIR/sheetpiler-plant"
DAEMON_CONFIG="$SCENARIO_DIR/sheetpilerd.toml"

# The nominal stroke of the plant's built-in operator script and of `sheetpilerd simulate`:
# 55 s of simulated time (the script ends at 53 s, simulate runs 2 s past it).
# shellcheck disable=SC2034 # used by the scenarios
NOMINAL_DURATION_S=55

# analyze ARGS...: the scenario analysis script (see analyze.py --help).
analyze() {
    "$VCAN_PYTHON" "$VCAN_TESTS_DIR/analyze.py" --dbc "$VCAN_DBC" "$@"
}

# start_bus_log NAME [CANDUMP_ARGS...]: start_candump with a receive buffer large enough for
# a whole stroke (VCAN_CANDUMP_RCVBUF_BYTES): the scenarios count frames, none may be lost.
start_bus_log() {
    local name="$1"
    shift
    start_candump "$name" -r "$VCAN_CANDUMP_RCVBUF_BYTES" "$@"
}

# wait_for_logged FRAME [TIMEOUT_S] [LOG] [COUNT]: wait_for_frame for a whole frame ID#DATA or
# an 8-digit identifier as candump writes it (upper case), with grep instead of awk: in the
# emulated VM, polling a stroke's log with awk took a core away from the processes under test.
wait_for_logged() {
    local want="$1" timeout_s="${2:-$VCAN_FRAME_TIMEOUT_S}" path count="${4:-1}"
    path="$(candump_log "${3:-}")"
    [[ "$want" == *#* ]] || want="$want#"
    if ! _poll_until "$timeout_s" _logged_at_least "$path" " $want" "$count"; then
        fail "$want: fewer than $count frames in $path after ${timeout_s}s (found $(grep -cF " $want" "$path" || true))"
        return 1
    fi
    log "seen $count x $want"
}

_logged_at_least() {
    local n
    n="$(grep -cF "$2" "$1" 2>/dev/null)" || true
    ((${n:-0} >= $3))
}

# wait_for_cycles N [LOG]: wait until LOG (default: the last candump) holds the SimSync of
# cycle N-1 and the ValveCmd frames of N cycles (N - CLAIM_CYCLES): the last cycle has been
# logged (candump may lag behind the processes by seconds in the VM).
wait_for_cycles() {
    local n="$1" log_name="${2:-}"
    wait_for_logged "$(sim_sync_frame $((n - 1)))" "$VCAN_FRAME_TIMEOUT_S" "$log_name"
    wait_for_logged 0CFF20A0 "$VCAN_FRAME_TIMEOUT_S" "$log_name" $((n - CLAIM_CYCLES))
}

# make_daemon_config: DAEMON_CONFIG = config/sheetpilerd.toml for lock-step on VCAN_IFACE.
make_daemon_config() {
    local out="$DAEMON_CONFIG"
    sed -e 's/^trigger = "timer"/trigger = "sim-sync"/' \
        -e "s/^interface = \"[^\"]*\"/interface = \"$VCAN_IFACE\"/" \
        "$VCAN_REPO/config/sheetpilerd.toml" >"$out"
    grep -qx 'trigger = "sim-sync"' "$out" ||
        fail "make_daemon_config: no 'trigger = \"timer\"' line in config/sheetpilerd.toml to switch to sim-sync"
    grep -qx "interface = \"$VCAN_IFACE\"" "$out" ||
        fail "make_daemon_config: no 'interface = ...' line in config/sheetpilerd.toml"
}

# start_daemon: start sheetpilerd with DAEMON_CONFIG (background process "daemon") and wait
# until its socket receives, so that it sees the plant's first frame.
start_daemon() {
    local cfg="$DAEMON_CONFIG" before
    before="$(can_receiver_count)"
    start_bg daemon "$SHEETPILERD" run --config "$cfg" --interface "$VCAN_IFACE"
    wait_for_receivers $((before + 1))
}

# start_plant DURATION_S [TIMEOUT_MS] [PLANT_ARGS...]: start the lock-step plant
# (background process "plant"), true state in SCENARIO_DIR/trace.csv.
start_plant() {
    local duration_s="$1" timeout_ms="${2:-$VCAN_COMMAND_TIMEOUT_MS}"
    shift 2 || shift $#
    start_bg plant "$SHEETPILER_PLANT" --interface "$VCAN_IFACE" --clock lockstep \
        --command-timeout-ms "$timeout_ms" --duration-s "$duration_s" \
        --trace "$SCENARIO_DIR/trace.csv" --seed "$VCAN_SEED" "$@"
}

# stop_daemon: SIGTERM to the daemon; it must exit 0 (after its safe-state frame).
stop_daemon() {
    kill -TERM "$(bg_pid daemon)"
    wait_bg daemon "$VCAN_READY_TIMEOUT_S" || fail "the daemon did not exit 0 on SIGTERM"
}

# run_simulate OUT_DIR: `sheetpilerd simulate` with the scenario's config and seed, the
# in-process reference run (lock-step, 55 s). Its exit status only says whether the tracking
# bounds hold: the scenario judges that itself, so it is logged, not fatal.
run_simulate() {
    local out="$1" rc=0
    mkdir -p "$out"
    timed simulate "$SHEETPILERD" simulate --config "$DAEMON_CONFIG" --out "$out" --seed "$VCAN_SEED" \
        >"$out.log" 2>&1 || rc=$?
    log "sheetpilerd simulate exited with status $rc (1 = its tracking bounds missed; see $(basename "$out").log)"
    ((rc == 0 || rc == 1)) || fail "sheetpilerd simulate failed with status $rc"
    [[ -s "$out/frames.log" ]] || fail "sheetpilerd simulate wrote no $out/frames.log"
}

# use_reference: REFERENCE = a directory with the reference run (frames.log, trace.csv) of
# DAEMON_CONFIG and VCAN_SEED. run makes it once on the host before the scenarios
# (VCAN_REFERENCE_DIR: the run takes 1 s there and 30-50 s in the emulated VM, and three
# scenarios compare with it); when there is none, or it was made from another configuration,
# the scenario runs simulate itself.
use_reference() {
    local ref="${VCAN_REFERENCE_DIR:-}"
    if [[ -n "$ref" && -s "$ref/simulate/frames.log" ]] && cmp -s "$ref/sheetpilerd.toml" "$DAEMON_CONFIG"; then
        REFERENCE="$ref/simulate"
        log "reference run: $REFERENCE (made on the host before the scenarios, same config and seed)"
    else
        run_simulate "$SCENARIO_DIR/simulate"
        REFERENCE="$SCENARIO_DIR/simulate"
    fi
}

# same_valvecmds CYCLES FAILURE: the ValveCmd payloads answering the first CYCLES cycles
# (SCENARIO_DIR/valvecmd-simulate.txt of the reference run, valvecmd-vcan.txt of this one, as
# analyze.py valvecmds writes them) are byte-identical; otherwise the first differences and
# fail FAILURE.
same_valvecmds() {
    local n="$1" ref="$SCENARIO_DIR/valvecmd-simulate.txt" got="$SCENARIO_DIR/valvecmd-vcan.txt"
    if cmp -s <(head -n "$n" "$ref") <(head -n "$n" "$got"); then
        log "ok: the $n ValveCmd frames of the cycles are byte-identical to the reference run's"
    else
        diff <(head -n "$n" "$ref" | nl) <(head -n "$n" "$got" | nl) | head -10 >&2 || true
        fail "$2 (diff above: < reference, > vcan; first column = cycle + 1)"
    fi
}

# divergence_context: what the daemon and the plant said that may explain a run that left
# the reference run's path (a lock-step run is deterministic; a difference is a lost, late or
# reordered frame, or a send that failed): the daemon's exit line (its bus and decode error
# counts) and its and the plant's warnings and errors, to stderr, so that the CI log keeps
# them when the results directory is gone.
divergence_context() {
    local f
    for f in daemon plant; do
        [[ -s "$SCENARIO_DIR/$f.log" ]] || continue
        echo "--- $f.log: exit line, warnings and errors (first 12)" >&2
        sed 's/\x1b\[[0-9;]*m//g' "$SCENARIO_DIR/$f.log" |
            grep -E ' (WARN|ERROR) |stopped|summary' | head -n 12 | cut -c1-300 >&2 || true
    done
}

# same_trace REFERENCE: SCENARIO_DIR/trace.csv (this run's true plant state) is identical to
# REFERENCE, the in-process run's; otherwise its first differences, what the daemon and the
# plant said (divergence_context) and fail.
same_trace() {
    if cmp -s "$1" "$SCENARIO_DIR/trace.csv"; then
        log "ok: trace.csv identical to simulate's"
    else
        diff "$1" "$SCENARIO_DIR/trace.csv" | head -4 >&2 || true
        divergence_context
        fail "trace.csv differs from simulate's (diff above: < simulate, > vcan)"
    fi
}

# sim_sync_frame CYCLE: the SimSync frame of lock-step cycle CYCLE (ID#DATA), for
# wait_for_frame: CycleIndex and SimTime (ms) little-endian, 10 ms per cycle.
sim_sync_frame() {
    local c="$1" t=$(($1 * 10))
    printf '08FF50FA#%02X%02X%02X%02X%02X%02X%02X%02X\n' \
        $((c & 255)) $((c >> 8 & 255)) $((c >> 16 & 255)) $((c >> 24 & 255)) \
        $((t & 255)) $((t >> 8 & 255)) $((t >> 16 & 255)) $((t >> 24 & 255))
}

# plant_command_timeouts: the plant's count of cycles it advanced without a valve command
# (from its "plant stopped" summary line).
plant_command_timeouts() {
    local n
    n="$(sed -n 's/.*command_timeouts: \([0-9]*\).*/\1/p' "$SCENARIO_DIR/plant.log" | tail -n1)"
    [[ -n "$n" ]] || fail "no command_timeouts figure in plant.log"
    printf '%s\n' "$n"
}

# start_contract_log NAME [CANDUMP_ARGS...]: a candump log (checked against the DBC) of the
# DBC's identifiers only, by kernel filters: for scenarios that also put foreign or
# malformed frames on the bus (those go to a raw dump, see start_raw_dump). A frame of a
# DBC identifier with a wrong length still passes the filters (they match identifiers).
start_contract_log() {
    local name="$1" filters
    shift
    # From the DBC's BO_ lines (extended identifiers carry bit 31 there); awk, because
    # starting Python with cantools costs 10-25 s in the VM.
    filters="$(awk '/^BO_ / { id = $2 + 0; if (id >= 2147483648) printf "%s%08X:1FFFFFFF", sep, id - 2147483648; else printf "%s%03X:7FF", sep, id; sep = "," }' "$VCAN_DBC")"
    [[ -n "$filters" ]] || fail "no message in $VCAN_DBC"
    start_candump_filtered "$name" "$filters" -r "$VCAN_CANDUMP_RCVBUF_BYTES" "$@"
}

# daemon_counter NAME: a figure of the daemon's exit line ("stopped; valves commanded to
# zero ... NAME=N"), e.g. decode_errors, counter_errors, counter_gaps, frames_accepted.
daemon_counter() {
    local n
    n="$(sed 's/\x1b\[[0-9;]*m//g' "$SCENARIO_DIR/daemon.log" |
        sed -n "s/.*stopped; valves commanded to zero.* $1=\([0-9]*\).*/\1/p" | tail -n1)"
    [[ -n "$n" ]] || fail "no $1 figure in the daemon's exit line (daemon.log)"
    printf '%s\n' "$n"
}

# start_sync_watch: a second candump, of SimSync frames only (candump-sync.log), for
# wait_for_cycle: a twelfth of the traffic, so it lags the plant far less than the full
# log, which in the VM can be a couple of hundred cycles behind.
start_sync_watch() {
    start_candump_filtered sync 08FF50FA:1FFFFFFF
}

# wait_for_cycle N [TIMEOUT_S]: wait until the plant has sent the SimSync of cycle N.
wait_for_cycle() {
    wait_for_logged "$(sim_sync_frame "$1")" "${2:-$VCAN_EXIT_TIMEOUT_S}" sync
}

# plant_commands_accepted: valve commands the plant's driver obeyed (its exit line). In
# lock-step every cycle's wait ends on one command: a run that compares frames expects
# exactly one accepted per cycle.
plant_commands_accepted() {
    local n
    n="$(sed -n 's/.*commands_accepted: \([0-9]*\).*/\1/p' "$SCENARIO_DIR/plant.log" | tail -n1)"
    [[ -n "$n" ]] || fail "no commands_accepted figure in plant.log"
    printf '%s\n' "$n"
}

# run_calibrate DURATION_S STEP_ARGS...: `sheetpilerd calibrate STEP_ARGS... --config
# DAEMON_CONFIG --interface VCAN_IFACE` in place of the daemon, against the plant started
# for DURATION_S with $SCENARIO_DIR/operator.toml as its technician and
# $SCENARIO_DIR/plant.toml as its configuration; the bus logged as "bus", calibrate's exit
# status written to $SCENARIO_DIR/calibrate.rc.
run_calibrate() {
    local duration_s="$1"
    shift
    start_bus_log bus
    local before
    before="$(can_receiver_count)"
    start_bg calibrate "$SHEETPILERD" calibrate "$@" --config "$DAEMON_CONFIG" \
        --interface "$VCAN_IFACE"
    wait_for_receivers $((before + 1))
    start_plant "$duration_s" "$VCAN_COMMAND_TIMEOUT_MS" --script "$SCENARIO_DIR/operator.toml" \
        --config "$SCENARIO_DIR/plant.toml"
    local rc=0
    timed calibrate wait_bg calibrate "$VCAN_EXIT_TIMEOUT_S" || rc=$?
    echo "$rc" >"$SCENARIO_DIR/calibrate.rc"
    stop_bg plant
    stop_candump bus
}

# judge_calibrate_released: what every run_calibrate scenario with enable released once
# must show: calibrate exited 0, the first ValveCmd after the release is zero and the one
# before it drove, and every DaemonStatus (at least 100) says Commissioning.
judge_calibrate_released() {
    assert_eq "calibrate exit status" 0 "$(cat "$SCENARIO_DIR/calibrate.rc")"
    analyze first-zero-after-release "$(candump_log bus)" | tee "$SCENARIO_DIR/release.txt" ||
        fail "the first ValveCmd after enable was released is not zero, or nothing was driven before (release.txt)"
    analyze events "$(candump_log bus)" DaemonStatus >"$SCENARIO_DIR/status.txt"
    # Mode 6 is Commissioning in the DBC's value table.
    local commissioning others
    commissioning="$(grep -c ' Mode=6 ' "$SCENARIO_DIR/status.txt" || true)"
    others="$(grep -v -c ' Mode=6 ' "$SCENARIO_DIR/status.txt" || true)"
    assert_ge "DaemonStatus frames saying Commissioning" "${commissioning:-0}" 100
    assert_eq "DaemonStatus frames saying another mode" 0 "${others:-0}"
}
