#!/usr/bin/env bash
# Self-test of the harness on the host: no CAN interface and no root needed.
#
# Usage: selftest.sh PYTHON   (a python3 with cantools)
#
# Checks on synthetic candump logs that the helpers of lib.sh count and match
# frames right and that their assertions and waits fail when they should, and
# that dbc-check.sh rejects unknown identifiers, wrong lengths and unparsable
# lines. run calls it before the scenarios: a harness that cannot fail proves
# nothing.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)"
PY="${1:?usage: $0 PYTHON}"

SCENARIO_NAME=selftest
SCENARIO_DIR="$(mktemp -d)"
VCAN_FRAME_TIMEOUT_S=0.3
VCAN_EXIT_TIMEOUT_S=0.3
VCAN_READY_TIMEOUT_S=2
# shellcheck source=vcan-tests/lib.sh
source "$HERE/lib.sh"
trap '_vcan_cleanup; rm -rf "$SCENARIO_DIR"' EXIT

checks=0
bad=0
# expect_ok WHAT CMD...: CMD must succeed. expect_fail WHAT CMD...: CMD must fail.
expect_ok() {
    local what="$1"
    shift
    checks=$((checks + 1))
    if ! ("$@") >/dev/null 2>&1; then
        echo "selftest: FAIL: $what (expected success)" >&2
        bad=$((bad + 1))
    fi
}
expect_fail() {
    local what="$1"
    shift
    checks=$((checks + 1))
    if ("$@") >/dev/null 2>&1; then
        echo "selftest: FAIL: $what (expected failure)" >&2
        bad=$((bad + 1))
    fi
}
# expect_out WHAT EXPECTED CMD...: CMD must print EXPECTED.
expect_out() {
    local what="$1" want="$2" got
    shift 2
    checks=$((checks + 1))
    got="$("$@" 2>&1)" || true
    if [[ "$got" != "$want" ]]; then
        echo "selftest: FAIL: $what: expected '$want', got '$got'" >&2
        bad=$((bad + 1))
    fi
}

log_path="$SCENARIO_DIR/candump-syn.log"
cat >"$log_path" <<'EOF'
(1.000000) vcan0 123#00
(1.001000) vcan0 0CF02990#0011223344556677
(1.002000) vcan0 0cf02990#0100000000000000
(1.003000) vcan0 00000123#00
EOF

# Matching: standard and extended identifiers are told apart by their digits, as
# candump prints them; case does not matter; a whole frame matches exactly.
expect_out "all frames" 4 count_frames syn
expect_out "standard id 123" 1 count_frames syn 123
expect_out "extended id 00000123" 1 count_frames syn 00000123
expect_out "extended id, lower case" 2 count_frames syn 0cf02990
expect_out "whole frame" 1 count_frames syn 0CF02990#0011223344556677
expect_out "whole frame, other data" 0 count_frames syn 0CF02990#0011223344556600
expect_out "log by path" 4 count_frames "$log_path"
expect_out "frames, upper case, in order" \
    "$(printf '%s\n' 123#00 0CF02990#0011223344556677 0CF02990#0100000000000000 00000123#00)" frames syn
expect_ok "wait_for_frame, present" wait_for_frame 0CF02990 "" syn 2
expect_fail "wait_for_frame, too few" wait_for_frame 0CF02990 "" syn 3
expect_fail "wait_for_frame, absent" wait_for_frame 7FF "" syn

# Assertions.
expect_ok "assert_eq equal" assert_eq x 5 5
expect_fail "assert_eq different" assert_eq x 5 6
expect_ok "assert_le below" assert_le x 1.5 2
expect_ok "assert_le equal" assert_le x 2 2
expect_fail "assert_le above" assert_le x 2.01 2
expect_ok "assert_ge above" assert_ge x 3 2.5
expect_fail "assert_ge below" assert_ge x 2 2.5

# Background processes: exit status, and a process that does not exit in time.
bg_status() {
    start_bg quick sh -c 'exit 3' >/dev/null
    local rc=0
    wait_bg quick >/dev/null || rc=$?
    echo "$rc"
}
expect_out "wait_bg passes the exit status on" 3 bg_status
bg_hang() {
    start_bg slow sleep 30
    wait_bg slow
}
expect_fail "wait_bg, still running after its timeout" bg_hang

# Seconds to microseconds, as the polling loops use them.
to_us_examples() {
    local a b c
    _to_us a 0.05
    _to_us b 30
    _to_us c 1.5
    echo "$a $b $c"
}
expect_out "_to_us" "50000 30000000 1500000" to_us_examples

# Live part and judgement: in the VM (VCAN_JUDGE=host) run_scenario leaves judge() for later
# and judge_scenario runs it, with what live() kept, as run does (its own bash, set -e);
# natively judge() follows live(). A judge() that fails fails there.
cat >"$SCENARIO_DIR/split.sh" <<'EOF'
live() {
    kept_list=(a "b c")
    kept_n="$KEPT_N"
    keep kept_list kept_n
}
judge() {
    assert_eq "kept_n" 3 "$kept_n" >/dev/null
    echo "judged ${kept_list[1]} $kept_n"
}
EOF
# split_phase live|judge|both [VCAN_JUDGE]: one phase of split.sh, in its own bash.
split_phase() {
    # shellcheck disable=SC2016 # expanded by the inner bash
    SCENARIO_DIR="$SCENARIO_DIR" VCAN_JUDGE="${2:-here}" bash -c 'set -euo pipefail; source "$1"; source "$2"
        case "$3" in live | both) run_scenario ;; judge) judge_scenario ;; esac' \
        _ "$HERE/lib.sh" "$SCENARIO_DIR/split.sh" "$1"
}
deferred() {
    KEPT_N="$1" split_phase live host >/dev/null
    [[ -f "$SCENARIO_DIR/judge.pending" ]] || return 1
    KEPT_N=0 split_phase judge
}
native() {
    KEPT_N=3 split_phase both | grep -v 'started\|ok:'
}
expect_out "judge() deferred to the host, with the kept variables" "judged b c 3" deferred 3
expect_fail "a failing judge() fails on the host" deferred 4
expect_out "judge() right after live() natively" "judged b c 3" native
rm -f "$SCENARIO_DIR/kept.sh" "$SCENARIO_DIR/judge.pending" "$SCENARIO_DIR/split.sh"

# dbc-check.sh: a DBC with one extended 8-byte and one standard 2-byte message.
dbc="$SCENARIO_DIR/test.dbc"
cat >"$dbc" <<'EOF'
VERSION ""

NS_ :

BS_:

BU_: A

BO_ 2364549520 Ext8: 8 A
 SG_ X : 0|16@1+ (1,0) [0|65535] "" Vector__XXX

BO_ 291 Std2: 2 A
 SG_ Y : 0|16@1+ (1,0) [0|65535] "" Vector__XXX

EOF
dbc_log() {
    printf '%s\n' "$@" >"$SCENARIO_DIR/candump-dbc.log"
    "$HERE/dbc-check.sh" "$PY" "$dbc" "$SCENARIO_DIR/candump-dbc.log"
}
expect_ok "dbc: known frames" dbc_log "(1.0) vcan0 0CF02990#0011223344556677" "(1.1) vcan0 123#0102"
expect_fail "dbc: unknown id" dbc_log "(1.0) vcan0 0CF02990#0011223344556677" "(1.1) vcan0 124#0102"
expect_fail "dbc: wrong data size" dbc_log "(1.0) vcan0 0CF02990#00112233"
expect_fail "dbc: unparsable line" dbc_log "(1.0) vcan0 123#0102" "garbage"

if ((bad)); then
    echo "selftest: $bad of $checks checks failed" >&2
    exit 1
fi
echo "selftest: $checks checks passed"
