# shellcheck shell=bash
# 00-bus-smoke: the bus and the logging work, with can-utils alone.
#
# cangen sends SMOKE_COUNT frames with an incrementing first byte, cansend one
# hand-written frame; the candump -L log must hold exactly these frames, in this
# order, unaltered. Every later scenario relies on this: a lost, reordered or
# corrupted frame here means the harness, not the daemon, is at fault.
#
# The identifier is the inclinometer's SSI2 frame (PGN 0xF029, source address
# 0x90, 8 bytes), so that the log also decodes with the project's DBC.

SMOKE_ID=0CF02990
SMOKE_COUNT=100
SMOKE_FRAME="$SMOKE_ID#0011223344556677"

start_candump bus
timed cangen cangen "$VCAN_IFACE" -n "$SMOKE_COUNT" -g 1 -e -I "$SMOKE_ID" -L 8 -D i
cansend "$VCAN_IFACE" "$SMOKE_FRAME"
# The hand-written frame is sent last: once it is logged, every frame before it is.
wait_for_frame "$SMOKE_FRAME"
stop_candump bus

assert_eq "frames in the log" $((SMOKE_COUNT + 1)) "$(count_frames bus)"
assert_eq "frames with id $SMOKE_ID" $((SMOKE_COUNT + 1)) "$(count_frames bus "$SMOKE_ID")"
assert_eq "copies of the hand-written frame" 1 "$(count_frames bus "$SMOKE_FRAME")"

# cangen -D i counts up in byte 0 from 0 and leaves the other bytes at 0.
expected="$(for ((k = 0; k < SMOKE_COUNT; k++)); do printf '%s#%02X00000000000000\n' "$SMOKE_ID" "$k"; done
    printf '%s\n' "$SMOKE_FRAME")"
actual="$(frames bus)"
if [[ "$actual" != "$expected" ]]; then
    diff <(printf '%s\n' "$expected") <(printf '%s\n' "$actual") | head -20 >&2 || true
    fail "the logged frames differ from the frames sent (diff above: < sent, > logged)"
fi
log "ok: all $((SMOKE_COUNT + 1)) frames logged in order and unaltered"

# candump -L stamps each frame with the reception time: it must not run backwards.
backwards="$(awk '{ t = substr($1, 2, length($1) - 2) + 0 } NR > 1 && t < prev { n++ } { prev = t } END { print n + 0 }' \
    "$(candump_log bus)")"
assert_eq "timestamps running backwards" 0 "$backwards"
