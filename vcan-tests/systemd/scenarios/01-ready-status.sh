# shellcheck shell=bash
# 01-ready-status: `systemctl start sheetpilerd@vcan0` is active (running) only after READY=1.
#
# The daemon is started with no plant on the bus: it opens its socket but sees no sensor
# set, so it must stay "activating". Then the bench plant unit starts (lock-step, its
# built-in stroke: enable pressed at 1 s): the daemon becomes active, `systemctl status`
# shows its STATUS= line, and the journal holds the mode change with its structured fields.
# Lock-step, because on its timer in the emulated VM the daemon overruns its cycle, stops
# feeding the watchdog and is killed within seconds (06-deadline-load measures that).
# shellcheck source=vcan-tests/systemd/units.sh
source "$VCAN_TESTS_DIR/systemd/units.sh"
trap 'stop_units; _vcan_cleanup' EXIT

reset_units
lockstep 300
receivers="$(can_receiver_count)"
systemctl start --no-block "$DAEMON_UNIT"
wait_for_receivers $((receivers + 1))
sleep 2
assert_eq "daemon state without sensors (2 s after its socket opened)" activating/start \
    "$(prop "$DAEMON_UNIT" ActiveState)/$(prop "$DAEMON_UNIT" SubState)"
systemctl start "$PLANT_UNIT"
wait_state "$DAEMON_UNIT" active
assert_eq "daemon sub-state" running "$(prop "$DAEMON_UNIT" SubState)"
# The built-in script presses enable at 1 s: wait for the mode to leave its start value.
sleep 5
status="$(prop "$DAEMON_UNIT" StatusText)"
log "StatusText: $status"
[[ -n "$status" ]] || fail "the daemon sent no STATUS="
systemctl status --no-pager "$DAEMON_UNIT" >"$SCENARIO_DIR/systemctl-status.txt" 2>&1 || true
grep -qF "Status: \"$status\"" "$SCENARIO_DIR/systemctl-status.txt" ||
    grep -qF "Status: \"" "$SCENARIO_DIR/systemctl-status.txt" ||
    fail "systemctl status shows no Status: line (systemctl-status.txt)"
log "ok: systemctl status shows the status line"
journalctl --no-pager -b -u "$DAEMON_UNIT" -o json MESSAGE="mode change" >"$SCENARIO_DIR/mode-changes.json" || true
n="$(grep -c '"MESSAGE":"mode change"' "$SCENARIO_DIR/mode-changes.json" || true)"
assert_ge "mode changes in the journal" "${n:-0}" 1
for field in F_FROM F_TO F_CAUSE; do
    grep -q "\"$field\":\"" "$SCENARIO_DIR/mode-changes.json" || fail "no field $field in the mode change entries"
done
log "ok: the mode change entries carry F_FROM, F_TO and F_CAUSE (tracing-journald prefixes the fields with F_)"
head -n 3 "$SCENARIO_DIR/mode-changes.json" | tr ',' '\n' | grep -E '"(FROM|TO|CAUSE|PRIORITY|SYSLOG_IDENTIFIER)"' || true
