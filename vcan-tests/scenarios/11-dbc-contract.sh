# shellcheck shell=bash
# 11-dbc-contract: the logs checked against the DBC hold contract traffic only, and the
# check catches what is outside the contract.
#
# Every candump-*.log of every scenario is decoded by run with cantools and
# dbc/sheetpiler.dbc after the scenarios (dbc-check.sh): an unknown identifier, a wrong
# data size or an unparsable line fails the scenario the log belongs to. Scenarios 07 and
# 08 put frames outside the contract on the bus on purpose; they keep those out of their
# candump-*.log (07: kernel filters with exactly the DBC's identifiers; 08: the injected
# frames removed from a raw dump, raw-*.log, which the check does not read).
#
# This scenario checks that mechanism on the bus: with a contract log (kernel filters from
# the DBC) and a raw dump running, it sends one frame of a foreign standard identifier, one
# of an extended identifier outside the DBC (a stroke PGN from a wrong source address),
# then a contract frame as a marker. The contract log must hold the marker alone and pass
# dbc-check.sh; the raw dump must hold all three and fail it, naming both foreign frames.
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

FOREIGN_STD=123#DEADBEEF
FOREIGN_EXT=0CFF1055#0011223344556677
MARKER=0CF02990#0011223344556677

live() {
    start_raw_dump all
    start_contract_log contract
    cansend "$VCAN_IFACE" "$FOREIGN_STD"
    cansend "$VCAN_IFACE" "$FOREIGN_EXT"
    cansend "$VCAN_IFACE" "$MARKER"
    wait_for_frame "$MARKER" "$VCAN_FRAME_TIMEOUT_S" contract
    wait_for_frame "$MARKER" "$VCAN_FRAME_TIMEOUT_S" "$(raw_dump_log all)"
    stop_candump contract
    stop_candump all

    assert_eq "frames in the contract log (the marker alone)" "$MARKER" "$(frames contract)"
    assert_eq "frames in the raw dump" 3 "$(count_frames "$(raw_dump_log all)")"
}

judge() {
    "$VCAN_TESTS_DIR/dbc-check.sh" "$VCAN_PYTHON" "$VCAN_DBC" "$(candump_log contract)" ||
        fail "the contract log does not decode with the DBC"
    log "ok: the contract log decodes with the DBC"
    rc=0
    "$VCAN_TESTS_DIR/dbc-check.sh" "$VCAN_PYTHON" "$VCAN_DBC" "$(raw_dump_log all)" >"$SCENARIO_DIR/raw-check.txt" || rc=$?
    assert_eq "dbc-check.sh status on the raw dump (1 = frames outside the DBC)" 1 "$rc"
    grep -q '0CFF1055\|Unknown frame id' "$SCENARIO_DIR/raw-check.txt" ||
        fail "dbc-check.sh did not name the foreign frames (raw-check.txt)"
    assert_eq "frames dbc-check.sh rejected in the raw dump" 2 "$(grep -c 'Unknown frame id' "$SCENARIO_DIR/raw-check.txt" || true)"
}
