# shellcheck shell=bash
# 03-watchdog: SIGSTOP the daemon in the middle of a feed (lock-step stroke, cycle 1000,
# 10 s: feeding since 8 s). Then:
#  - the valve driver's own command timeout zeroes the currents (ValveStatus currents 0,
#    DriverState Timeout) within a few cycles of the last ValveCmd;
#  - systemd's watchdog (WatchdogSec=1s) fires and the unit is restarted (NRestarts 1,
#    the restart within WatchdogSec + TimeoutAbortSec + RestartSec, measured);
#  - the restarted daemon sends only zero currents while the script still holds enable and
#    the lever (no new engagement).
# The plant waits at most 300 ms per cycle for a command (longer than a cycle of the slow
# emulated VM takes, shorter than the watchdog), so it goes
# on (slowly) while the daemon is stopped.
# shellcheck source=vcan-tests/systemd/units.sh
source "$VCAN_TESTS_DIR/systemd/units.sh"
trap 'stop_units; _vcan_cleanup' EXIT

STOP_CYCLE=1000
reset_units
lockstep 14 300
start_candump bus -r "$VCAN_CANDUMP_RCVBUF_BYTES"
start_candump_filtered sync "$ID_SIM_SYNC:1FFFFFFF"
systemctl start --no-block "$DAEMON_UNIT"
systemctl start "$PLANT_UNIT"
wait_state "$DAEMON_UNIT" active
pid="$(main_pid "$DAEMON_UNIT")"
# SimSync of cycle N: CycleIndex in the first 4 bytes, little endian.
printf -v idx '%08X' "$STOP_CYCLE"
frame="$ID_SIM_SYNC#${idx:6:2}${idx:4:2}${idx:2:2}${idx:0:2}"
_poll_until "$VCAN_EXIT_TIMEOUT_S" grep -q "$frame" "$(candump_log sync)" || fail "no SimSync of cycle $STOP_CYCLE"
kill -STOP "$pid"
_now_us t_stop
log "SIGSTOP to the daemon (pid $pid) at cycle $STOP_CYCLE"
_poll_until 30 _restarted "$pid" || fail "the daemon was not restarted within 30 s"
_now_us t_restart
wait_state "$DAEMON_UNIT" active
_now_us t_active
restart_s="$(awk -v a="$t_stop" -v b="$t_restart" 'BEGIN { printf "%.2f", (b - a) / 1e6 }')"
active_s="$(awk -v a="$t_stop" -v b="$t_active" 'BEGIN { printf "%.2f", (b - a) / 1e6 }')"
printf 'sigstop_to_new_main_pid_s %s\nsigstop_to_active_s %s\n' "$restart_s" "$active_s" >>"$SCENARIO_DIR/timings.txt"
log "new main process after ${restart_s}s, active after ${active_s}s"
assert_eq "restarts" 1 "$(prop "$DAEMON_UNIT" NRestarts)"
unit_journal "$DAEMON_UNIT"
grep -q "Watchdog timeout" "$SCENARIO_DIR/$DAEMON_UNIT.journal" || fail "no watchdog timeout in the journal"
log "ok: systemd reports the watchdog timeout"
limit="$(awk -v w="$(prop "$DAEMON_UNIT" WatchdogUSec)" -v a="$(prop "$DAEMON_UNIT" TimeoutAbortUSec)" \
    -v r="$(prop "$DAEMON_UNIT" RestartUSec)" 'function s(x) { return x ~ /ms$/ ? x / 1000 : x + 0 }
    BEGIN { print s(w) + s(a) + s(r) + 1 }')"
assert_le "SIGSTOP to the restarted process, s (WatchdogSec + TimeoutAbortSec + RestartSec + 1 s)" "$restart_s" "$limit"
wait_state "$PLANT_UNIT" inactive "$VCAN_EXIT_TIMEOUT_S"
systemctl stop "$DAEMON_UNIT"
sleep 1
stop_candump sync
stop_candump bus
# From the log: the last ValveCmd of the stopped process drove; the first ValveStatus after it
# with currents 0 and DriverState Timeout (low nibble of byte 6 = 2) came within 6 cycles;
# after the restart no ValveCmd but the zero one until the end of the stroke. The restarted
# process is told apart by its address claim (its first frame), not by a gap in the
# commands: in the loaded emulated VM the daemon can fall a few cycles behind before the
# SIGSTOP takes it, and a late command after such a gap is still the old process's.
frames bus | awk -v cmd="$ID_VALVE_CMD" -v st="$ID_VALVE_STATUS" -v sync="$ID_SIM_SYNC" -v claim="$ID_DAEMON_CLAIM" '
    function id(f) { return substr(f, 1, index(f, "#") - 1) }
    function data(f) { return substr(f, index(f, "#") + 1) }
    { f = $0 }
    id(f) == sync { cycle++ }
    id(f) == claim { claims++ }
    id(f) == cmd && claims < 2 { last_cmd = cycle; last = data(f); off = 0 }
    id(f) == cmd && claims >= 2 { after++; if (substr(data(f), 1, 12) != "000000000000") moved++ }
    id(f) == st && last_cmd && !off && claims < 2 && cycle > last_cmd + 1 &&
        substr(data(f), 1, 12) == "000000000000" && substr(data(f), 14, 1) == "2" { off = cycle }
    END {
        printf "daemon_address_claims %d\nlast_valvecmd_cycle %d\nlast_valvecmd %s\ndriver_off_cycle %d\nvalvecmds_after_restart %d\nmoving_after_restart %d\n",
            claims, last_cmd, last, off, after, moved
    }' >"$SCENARIO_DIR/watchdog.txt"
cat "$SCENARIO_DIR/watchdog.txt"
last="$(awk '$1 == "last_valvecmd" { print $2 }' "$SCENARIO_DIR/watchdog.txt")"
[[ "${last:0:12}" != 000000000000 ]] || fail "the last ValveCmd before the stop was zero: nothing was moving"
off="$(awk '$1 == "driver_off_cycle" { print $2 }' "$SCENARIO_DIR/watchdog.txt")"
last_cycle="$(awk '$1 == "last_valvecmd_cycle" { print $2 }' "$SCENARIO_DIR/watchdog.txt")"
assert_eq "address claims of the daemon (the first process and the restarted one)" 2 "$(awk '$1 == "daemon_address_claims" { print $2 }' "$SCENARIO_DIR/watchdog.txt")"
((off > 0)) || fail "the valve driver never reported zero currents with Timeout"
assert_le "cycles from the last ValveCmd to the driver's timeout" $((off - last_cycle)) 6
assert_ge "ValveCmd frames of the restarted daemon" "$(awk '$1 == "valvecmds_after_restart" { print $2 }' "$SCENARIO_DIR/watchdog.txt")" 100
assert_eq "non-zero ValveCmd frames of the restarted daemon" 0 "$(awk '$1 == "moving_after_restart" { print $2 }' "$SCENARIO_DIR/watchdog.txt")"
