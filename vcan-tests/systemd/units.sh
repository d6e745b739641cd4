# shellcheck shell=bash
# Helpers of the systemd scenarios (sourced after lib.sh): the installed units, their
# configuration and what systemd says about them.
#
# The scenarios change only what a person would: the installed /etc/sheetpiler files and
# drop-ins under /etc/systemd/system/UNIT.d/; every scenario starts from the defaults
# (reset_units) and stops both units at its end.

DAEMON_UNIT="sheetpilerd@$VCAN_IFACE.service"
PLANT_UNIT="sheetpiler-plant@$VCAN_IFACE.service"
ETC_CONFIG=/etc/sheetpiler/sheetpilerd.toml
# Identifiers as candump prints them (dbc/sheetpiler.dbc).
ID_VALVE_CMD=0CFF20A0
ID_VALVE_STATUS=0CFF2180
ID_SIM_SYNC=08FF50FA
# The daemon's J1939 address claim (AddressClaimed from its source address): its first frame.
ID_DAEMON_CLAIM=18EEFFA0

# prop UNIT PROPERTY: one property of a unit (systemctl show).
prop() {
    systemctl show -p "$2" --value "$1"
}

# reset_units: both units stopped and reset, the default config installed, no drop-ins.
reset_units() {
    systemctl stop "$DAEMON_UNIT" "$PLANT_UNIT" 2>/dev/null || true
    systemctl reset-failed "$DAEMON_UNIT" "$PLANT_UNIT" 2>/dev/null || true
    install -m 0644 "$VCAN_REPO/config/sheetpilerd.toml" "$ETC_CONFIG"
    # daemon-reload takes seconds in the emulated VM: only when a drop-in goes.
    if [[ -e "/etc/systemd/system/$DAEMON_UNIT.d" || -e "/etc/systemd/system/$PLANT_UNIT.d" ]]; then
        rm -rf "/etc/systemd/system/$DAEMON_UNIT.d" "/etc/systemd/system/$PLANT_UNIT.d"
        systemctl daemon-reload
    fi
}

# set_config KEY VALUE: set `KEY = VALUE` in the installed daemon config (the key's line).
set_config() {
    sed -i "s/^$1 = .*/$1 = $2/" "$ETC_CONFIG"
    grep -qx "$1 = $2" "$ETC_CONFIG" || fail "could not set $1 in $ETC_CONFIG"
    cp "$ETC_CONFIG" "$SCENARIO_DIR/sheetpilerd.toml"
}

# plant_args ARGS...: a drop-in running the plant unit's command line without its --clock,
# with ARGS instead (e.g. --clock realtime --duration-s 20).
plant_args() {
    local dir="/etc/systemd/system/$PLANT_UNIT.d" exec_start
    exec_start="$(grep '^ExecStart=' /usr/local/lib/systemd/system/sheetpiler-plant@.service)"
    exec_start="${exec_start/ --clock realtime/}"
    mkdir -p "$dir"
    printf '[Service]\nExecStart=\n%s %s\n' "$exec_start" "$*" >"$dir/scenario.conf"
    cp "$dir/scenario.conf" "$SCENARIO_DIR/plant-dropin.conf"
    systemctl daemon-reload
}

# lockstep DURATION_S [TIMEOUT_MS]: the plant in lock-step for DURATION_S simulated seconds,
# the daemon on its SimSync frames (as the vcan suite runs them).
lockstep() {
    set_config trigger '"sim-sync"'
    plant_args --clock lockstep --duration-s "$1" --command-timeout-ms "${2:-$VCAN_COMMAND_TIMEOUT_MS}"
}

# wait_state UNIT STATE [TIMEOUT_S]: wait until ActiveState of UNIT is STATE.
wait_state() {
    local timeout_s="${3:-$VCAN_READY_TIMEOUT_S}"
    if ! _poll_until "$timeout_s" _state_is "$1" "$2"; then
        fail "$1: not $2 after ${timeout_s}s (ActiveState=$(prop "$1" ActiveState), SubState=$(prop "$1" SubState))"
        return 1
    fi
    log "$1 is $2"
}

_state_is() {
    [[ "$(prop "$1" ActiveState)" == "$2" ]]
}

# main_pid UNIT: the unit's main process (0 if none).
main_pid() {
    prop "$1" MainPID
}

# unit_journal UNIT [ARGS...]: the unit's journal of this boot into SCENARIO_DIR/UNIT.journal.
unit_journal() {
    local unit="$1"
    shift
    journalctl --no-pager -b -u "$unit" "$@" >"$SCENARIO_DIR/$unit.journal" 2>&1 || true
}

# stop_units: stop both units at the end of a scenario (and keep their journal).
stop_units() {
    systemctl stop "$DAEMON_UNIT" "$PLANT_UNIT" 2>/dev/null || true
    unit_journal "$DAEMON_UNIT"
    unit_journal "$PLANT_UNIT"
}

# _restarted OLD_PID: the daemon unit has a main process other than OLD_PID.
_restarted() {
    local pid
    pid="$(main_pid "$DAEMON_UNIT")"
    [[ "$pid" != 0 && "$pid" != "$1" ]]
}
