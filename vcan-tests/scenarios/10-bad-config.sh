# shellcheck shell=bash
# 10-bad-config: the daemon refuses a configuration with an invalid value.
#
# config/sheetpilerd.toml with operator.line_angle_deg = 99 (allowed: [-30, 30]): the
# daemon must exit with status 78 (EX_CONFIG), its message must name the key, and it must
# not put a single frame on the bus. To know candump has seen everything the daemon could
# have sent, a marker frame (the inclinometer's SSI2, in the DBC) is sent after the exit:
# once it is logged, the log must hold that frame alone.
# shellcheck source=vcan-tests/stroke.sh
source "$VCAN_TESTS_DIR/stroke.sh"

MARKER=0CF02990#0011223344556677

make_daemon_config
sed -i 's/^line_angle_deg = .*/line_angle_deg = 99.0/' "$DAEMON_CONFIG"
grep -qx 'line_angle_deg = 99.0' "$DAEMON_CONFIG" || fail "could not set line_angle_deg in the config"

start_candump bus
rc=0
"$SHEETPILERD" run --config "$DAEMON_CONFIG" --interface "$VCAN_IFACE" \
    </dev/null >"$SCENARIO_DIR/daemon.log" 2>&1 || rc=$?
log "sheetpilerd run exited with status $rc: $(sed 's/\x1b\[[0-9;]*m//g' "$SCENARIO_DIR/daemon.log" | tail -n1)"
cansend "$VCAN_IFACE" "$MARKER"
wait_for_frame "$MARKER"
stop_candump bus

assert_eq "exit status of the daemon on a bad config" 78 "$rc"
grep -q 'line_angle_deg' "$SCENARIO_DIR/daemon.log" || fail "the daemon's message does not name the key line_angle_deg"
log "ok: the message names line_angle_deg"
assert_eq "frames on the bus (the marker alone)" 1 "$(count_frames bus)"
