# shellcheck shell=bash
# 04-bad-config: an invalid installed config (operator.line_angle_deg = 99): the unit fails
# with exit status 78, systemd does not restart it (RestartPreventExitStatus=78), the
# journal names the key, and not one frame reaches the bus (a marker frame sent afterwards
# is the log's only frame).
# shellcheck source=vcan-tests/systemd/units.sh
source "$VCAN_TESTS_DIR/systemd/units.sh"
trap 'stop_units; _vcan_cleanup' EXIT

MARKER=0CF02990#0011223344556677
reset_units
set_config line_angle_deg 99.0
start_candump bus
systemctl start "$DAEMON_UNIT" && fail "systemctl start succeeded with a bad config"
# Longer than RestartSec (1 s): a restart would have happened by then.
sleep 3
assert_eq "daemon state" failed "$(prop "$DAEMON_UNIT" ActiveState)"
assert_eq "result" exit-code "$(prop "$DAEMON_UNIT" Result)"
assert_eq "exit status" 78 "$(prop "$DAEMON_UNIT" ExecMainStatus)"
assert_eq "restarts" 0 "$(prop "$DAEMON_UNIT" NRestarts)"
unit_journal "$DAEMON_UNIT"
grep -q line_angle_deg "$SCENARIO_DIR/$DAEMON_UNIT.journal" || fail "the journal does not name line_angle_deg"
log "ok: the journal names line_angle_deg"
cansend "$VCAN_IFACE" "$MARKER"
wait_for_frame "$MARKER"
stop_candump bus
assert_eq "frames on the bus (the marker alone)" 1 "$(count_frames bus)"
