# shellcheck shell=bash
# 00-boot-install: systemd is PID 1, the boot finished, install.sh (run by guest.sh as a
# user would: `systemd/install.sh --bin-dir DIR --bench`) put the units where systemd finds
# them, and systemd-networkd created vcan0 from 80-vcan0.netdev and brought it up.
# shellcheck source=vcan-tests/systemd/units.sh
source "$VCAN_TESTS_DIR/systemd/units.sh"

assert_eq "PID 1" systemd "$(ps -o comm= -p 1)"
state="$(systemctl is-system-running || true)"
systemctl --failed --no-pager >"$SCENARIO_DIR/failed-units.txt" 2>&1 || true
assert_eq "system state" running "$state"
for unit in "$DAEMON_UNIT" "$PLANT_UNIT"; do
    assert_eq "$unit load state" loaded "$(prop "$unit" LoadState)"
    assert_eq "$unit fragment" "/usr/local/lib/systemd/system/${unit%%@*}@.service" "$(prop "$unit" FragmentPath)"
done
networkctl status --no-pager "$VCAN_IFACE" >"$SCENARIO_DIR/networkctl.txt" 2>&1 || true
grep -q 'Network File: /usr/local/lib/systemd/network/80-vcan0.network' "$SCENARIO_DIR/networkctl.txt" ||
    fail "networkd does not manage $VCAN_IFACE with 80-vcan0.network (networkctl.txt)"
log "ok: networkd manages $VCAN_IFACE with 80-vcan0.network"
ip -details link show dev "$VCAN_IFACE" >"$SCENARIO_DIR/link.txt"
grep -qw vcan "$SCENARIO_DIR/link.txt" || fail "$VCAN_IFACE is not a vcan interface"
grep -q '[<,]UP[,>]' "$SCENARIO_DIR/link.txt" || fail "$VCAN_IFACE is not up"
log "ok: $VCAN_IFACE is a vcan interface and up"
