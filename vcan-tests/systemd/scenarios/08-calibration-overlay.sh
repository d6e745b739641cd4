# shellcheck shell=bash
# 08-calibration-overlay: the calibration overlay in the state directory, read by the daemon
# under the unit's confinement (ProtectSystem=strict, DynamicUser, StateDirectory=).
#
# A technician's calibration.toml (what `sheetpilerd calibrate valves` writes) for the
# installed config's machine goes into /var/lib/sheetpiler: the daemon's journal says it was
# applied and what it changed (F_CHANGES). The same file for another machine
# (unit_number) makes the start fail with status 78, no restart, the journal naming both
# machines. The file is removed at the end (the other scenarios run on the data sheet).
# shellcheck source=vcan-tests/systemd/units.sh
source "$VCAN_TESTS_DIR/systemd/units.sh"
OVERLAY=/var/lib/sheetpiler/calibration.toml
trap 'rm -f "$OVERLAY"; stop_units; _vcan_cleanup' EXIT

reset_units
# The state directory exists once the unit has started (07 did; start it here regardless).
if [[ ! -d /var/lib/sheetpiler ]]; then
    systemctl start --no-block "$DAEMON_UNIT"
    _poll_until "$VCAN_READY_TIMEOUT_S" test -d /var/lib/sheetpiler || fail "no state directory"
    systemctl stop "$DAEMON_UNIT"
fi

write_overlay() { # write_overlay UNIT_NUMBER
    cat >"$OVERLAY" <<EOF
format = 1
created = "2026-12-21T19:00:00Z"
source = "vcan-tests/systemd 08"

[machine]
unit_number = "$1"
serial_number = "unset"

[valves.boom.extend]
start_current_ma = 352.0
uncertainty_ma = 2.0
residual_mm_per_s = 0.2
points = 4

[valves.boom.retract]
start_current_ma = 380.0
uncertainty_ma = 2.0
residual_mm_per_s = 0.1
points = 4
EOF
    chmod 0644 "$OVERLAY"
    cp "$OVERLAY" "$SCENARIO_DIR/calibration-$1.toml"
}

# This machine's overlay: applied (the installed config has unit_number "unset").
grep -qx 'unit_number = "unset"' "$ETC_CONFIG" || fail "the installed config's unit_number is not \"unset\""
write_overlay unset
since="$(date '+%Y-%m-%d %H:%M:%S')"
systemctl start --no-block "$DAEMON_UNIT"
_applied() {
    journalctl --no-pager -u "$DAEMON_UNIT" --since "$since" -o json \
        MESSAGE="calibration overlay applied" >"$SCENARIO_DIR/applied.json" 2>/dev/null || true
    [[ -s "$SCENARIO_DIR/applied.json" ]]
}
_poll_until "$VCAN_READY_TIMEOUT_S" _applied || fail "no 'calibration overlay applied' in the journal"
grep -q '"F_CHANGES":"boom 400.0/400.0 → 352.0/380.0 mA, arm 400.0/400.0 mA (not measured)' \
    "$SCENARIO_DIR/applied.json" || fail "the journal does not show the boom's new start currents"
log "ok: the daemon applied the overlay from its state directory (boom 352/380 mA)"
systemctl stop "$DAEMON_UNIT"

# Another machine's overlay: refused, exit 78, no restart.
write_overlay EX-OTHER
systemctl reset-failed "$DAEMON_UNIT" 2>/dev/null || true
systemctl start "$DAEMON_UNIT" && fail "systemctl start succeeded with another machine's overlay"
sleep 3
assert_eq "daemon state" failed "$(prop "$DAEMON_UNIT" ActiveState)"
assert_eq "exit status" 78 "$(prop "$DAEMON_UNIT" ExecMainStatus)"
assert_eq "restarts" 0 "$(prop "$DAEMON_UNIT" NRestarts)"
unit_journal "$DAEMON_UNIT"
grep -q "EX-OTHER" "$SCENARIO_DIR/$DAEMON_UNIT.journal" || fail "the journal does not name the overlay's machine"
log "ok: another machine's overlay is refused and named"
