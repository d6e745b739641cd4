# shellcheck shell=bash
# 02-bench-stroke: the bench plant unit drives the nominal stroke (its built-in script:
# enable at 1 s, feed at 3 m/min from 8 s) with the daemon under systemd, in lock-step
# (drop-in: --clock lockstep --duration-s; config trigger = "sim-sync"), so that the result
# does not depend on the emulated machine's speed. VCAN_SYSTEMD_STROKE_S simulated seconds
# (default 30: 22 s of feed; the whole script is 55 s, which the vcan suite's 01 compares
# byte for byte with `simulate`; here it would add 1-3 min to the suite).
#
# Asserts: the plant unit ends by itself with success; every SimSync cycle after the
# daemon's address claim (J1939-81: 250 ms without commands) got exactly one ValveCmd; once
# the daemon was heard the plant never advanced without a command (before it, at most two
# waits); the daemon drove (non-zero currents) and went through align and feed (journal); a
# plant frozen for 3 s (longer than WatchdogSec) does not get the waiting daemon restarted.
# shellcheck source=vcan-tests/systemd/units.sh
source "$VCAN_TESTS_DIR/systemd/units.sh"
trap 'stop_units; _vcan_cleanup' EXIT

STROKE_S="${VCAN_SYSTEMD_STROKE_S:-30}"
reset_units
lockstep "$STROKE_S"
start_candump bus -r "$VCAN_CANDUMP_RCVBUF_BYTES"
systemctl start --no-block "$DAEMON_UNIT"
systemctl start "$PLANT_UNIT"
wait_state "$DAEMON_UNIT" active
# A plant slower than the watchdog (3 s frozen against WatchdogSec=1s): in lock-step the clock
# is the plant's, and the waiting daemon is not hung, so systemd must not restart it.
sleep 2
systemctl kill --signal=SIGSTOP "$PLANT_UNIT"
sleep 3
systemctl kill --signal=SIGCONT "$PLANT_UNIT"
log "froze the plant for 3 s"
wait_state "$PLANT_UNIT" inactive "$VCAN_EXIT_TIMEOUT_S"
assert_eq "daemon restarts (watchdog) while the plant was frozen or slow" 0 "$(prop "$DAEMON_UNIT" NRestarts)"
assert_eq "daemon state at the end of the stroke" active "$(prop "$DAEMON_UNIT" ActiveState)"
assert_eq "plant unit result" success "$(prop "$PLANT_UNIT" Result)"
assert_eq "plant exit status" 0 "$(prop "$PLANT_UNIT" ExecMainStatus)"
systemctl stop "$DAEMON_UNIT"
wait_for_frame "$ID_SIM_SYNC" 5
sleep 1
stop_candump bus
unit_journal "$PLANT_UNIT"
unit_journal "$DAEMON_UNIT"
journalctl --no-pager -b -u "$PLANT_UNIT" -o json MESSAGE="plant stopped" >"$SCENARIO_DIR/plant-stopped.json" || true
timeouts="$(sed -n 's/.*command_timeouts: \([0-9]*\).*/\1/p' "$SCENARIO_DIR/plant-stopped.json" | tail -n1)"
assert_eq "cycles the plant advanced without a valve command" 0 "${timeouts:-missing}"
# Cycles before the daemon was heard at all: the plant starts first (Before=), and a daemon
# slower to claim its address than the plant's wait (a loaded emulated VM) costs one of them.
early="$(sed -n 's/.*cycles_before_daemon: \([0-9]*\).*/\1/p' "$SCENARIO_DIR/plant-stopped.json" | tail -n1)"
[[ -n "$early" ]] || fail "no cycles_before_daemon figure in the plant's journal"
# (at most 2: the daemon heard within three of the plant's waits, 15 s at the default)
assert_le "cycles the plant advanced before the daemon was heard" "$early" 2
syncs="$(count_frames bus "$ID_SIM_SYNC")"
cmds="$(count_frames bus "$ID_VALVE_CMD")"
log "SimSync frames $syncs, ValveCmd frames $cmds"
assert_ge "SimSync cycles ($STROKE_S s at 10 ms)" "$syncs" $((STROKE_S * 100))
# One ValveCmd per cycle after the daemon's address claim (CLAIM_CYCLES without one), plus
# the safe-state frame if the daemon is stopped before its watchdog fires (in lock-step, once
# the plant has ended, no cycle feeds it).
claims="$(sed -n 's/.*daemon_claims: \([0-9]*\).*/\1/p' "$SCENARIO_DIR/plant-stopped.json" | tail -n1)"
assert_eq "daemon starts (address claims) the plant saw" 1 "${claims:-missing}"
accepted="$(sed -n 's/.*commands_accepted: \([0-9]*\).*/\1/p' "$SCENARIO_DIR/plant-stopped.json" | tail -n1)"
assert_eq "valve commands the plant obeyed (one per cycle after the address claim)" \
    $((syncs - CLAIM_CYCLES - early)) "${accepted:-missing}"
assert_ge "ValveCmd frames" "$cmds" $((syncs - CLAIM_CYCLES - early))
assert_le "ValveCmd frames" "$cmds" $((syncs - CLAIM_CYCLES - early + 1))
driving="$(frames bus | grep "^$ID_VALVE_CMD#" | grep -vc "^$ID_VALVE_CMD#000000000000" || true)"
assert_ge "ValveCmd frames with a non-zero current" "$driving" $(((STROKE_S - 10) * 100))
# (into a file first: `journalctl | grep -q` fails under pipefail when grep stops early)
journalctl --no-pager -b -u "$DAEMON_UNIT" -o json MESSAGE="mode change" >"$SCENARIO_DIR/mode-changes.json" || true
for mode in align feed; do
    grep -q "\"F_TO\":\"$mode\"" "$SCENARIO_DIR/mode-changes.json" ||
        fail "no mode change to $mode in the daemon's journal"
    log "ok: the daemon went to $mode"
done
