#!/usr/bin/env bash
# Runs the vcan scenarios on a real SocketCAN interface: inside the test VM, or
# natively on a machine with vcan. Normally started by vcan-tests/run.
#
# Usage: scenarios.sh RESULTS_DIR
#
# Reads RESULTS_DIR/run.env (written by run) for the settings, brings up
# VCAN_IFACE (creating it when it does not exist, which needs root), then runs
# every vcan-tests/scenarios/NN-name.sh (VCAN_SCENARIOS_DIR/NN-name.sh, if set:
# the systemd suite's) in order (those matching VCAN_ONLY, if set), each in its own bash process with lib.sh sourced. Per scenario, logs go
# to RESULTS_DIR/<name>/ and a line "<name> PASS|FAIL <seconds>" to
# RESULTS_DIR/summary.txt. The exit status is also written to
# RESULTS_DIR/scenarios.rc, so that run can check the VM passed it on:
#   0 all scenarios passed, 1 some failed, 3 the interface could not be brought
#   up, 4 no scenario matched, 5 usage error.
set -euo pipefail

if [[ $# -ne 1 || ! -d "$1" ]]; then
    echo "usage: $0 RESULTS_DIR (an existing directory)" >&2
    exit 5
fi
RESULTS="$(cd "$1" && pwd -P)"
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)"

if [[ -f "$RESULTS/run.env" ]]; then
    # shellcheck source=/dev/null
    source "$RESULTS/run.env"
fi
# shellcheck source=vcan-tests/config.sh
source "$HERE/config.sh"
# shellcheck source=vcan-tests/tee-wait.sh
source "$HERE/tee-wait.sh"

CREATED_IFACE=0
# Live candump logs go to a local directory and are moved to the results at the end of
# each scenario (lib.sh): in the VM the results folder is a 9p share, and candump, which
# flushes every frame, fell a minute behind a stroke writing there. In the VM /tmp may be
# the host's read-only one; /run is a tmpfs there.
VCAN_LIVE_DIR="$(mktemp -d 2>/dev/null || mktemp -d /run/vcan-live.XXXXXX 2>/dev/null || true)"
export VCAN_LIVE_DIR
# The binaries under test, copied next to the live logs once: in the VM they are on the 9p
# share, where every start of a 20 MB binary faulted its pages in over 9p (4-5 s a start).
if [[ -n "$VCAN_LIVE_DIR" && -n "${VCAN_BIN_DIR:-}" && "${VCAN_COPY_BINARIES:-1}" == 1 ]]; then
    mkdir -p "$VCAN_LIVE_DIR/bin"
    for bin in sheetpilerd sheetpiler-plant examples/vcan_echo; do
        [[ ! -x "$VCAN_BIN_DIR/$bin" ]] || cp "$VCAN_BIN_DIR/$bin" "$VCAN_LIVE_DIR/bin/"
    done
    VCAN_BIN_DIR="$VCAN_LIVE_DIR/bin"
    export VCAN_BIN_DIR
fi
# shellcheck disable=SC2317 # called by the EXIT trap
finish() {
    local rc=$?
    [[ -z "$VCAN_LIVE_DIR" ]] || rm -rf "$VCAN_LIVE_DIR"
    tee_wait_cleanup
    if ((CREATED_IFACE)); then
        ip link delete dev "$VCAN_IFACE" 2>/dev/null || true
    fi
    echo "$rc" >"$RESULTS/scenarios.rc"
    date +%s.%N >"$RESULTS/scenarios.finished"
}
trap finish EXIT
trap 'exit 143' TERM
trap 'exit 130' INT

date +%s.%N >"$RESULTS/scenarios.started"
{
    echo "kernel: $(uname -r)"
    echo "live_log_dir: ${VCAN_LIVE_DIR:-none (logs written to the results directly)}"
    echo "uptime_at_start_s: $(cut -d' ' -f1 /proc/uptime)"
    echo "host: $(uname -n)"
} >"$RESULTS/environment.txt"

# --- bring up the interface --------------------------------------------------
bring_up() {
    if ! ip link show dev "$VCAN_IFACE" >/dev/null 2>&1; then
        modprobe vcan 2>/dev/null || true
        if ! ip link add dev "$VCAN_IFACE" type vcan; then
            echo "error: cannot create $VCAN_IFACE (no vcan in this kernel, or not root)" >&2
            return 1
        fi
        CREATED_IFACE=1
    fi
    # CAN_RAW is loaded on the first socket() by most kernels; load it up front so
    # that /proc/net/can (used to see when a receiver is ready) exists from the start.
    modprobe can_raw 2>/dev/null || true
    if ! ip -details link show dev "$VCAN_IFACE" | grep -qw vcan; then
        echo "error: $VCAN_IFACE exists but is not a vcan interface" >&2
        return 1
    fi
    if ! ip link show dev "$VCAN_IFACE" | grep -q '[<,]UP[,>]'; then
        if ! ip link set up dev "$VCAN_IFACE"; then
            echo "error: cannot set $VCAN_IFACE up (not root?)" >&2
            return 1
        fi
    fi
    ip -details link show dev "$VCAN_IFACE" >"$RESULTS/interface.txt"
}
if ! bring_up; then
    echo "vcan: the interface $VCAN_IFACE could not be brought up" >&2
    exit 3
fi
echo "scenarios: $VCAN_IFACE is up on kernel $(uname -r)"

# --- run the scenarios -------------------------------------------------------
matches_filter() {
    local name="$1" f
    [[ -z "${VCAN_ONLY:-}" ]] && return 0
    for f in ${VCAN_ONLY//,/ }; do
        [[ "$name" == *"$f"* ]] && return 0
    done
    return 1
}

: >"$RESULTS/summary.txt"
ran=0
failed=0
for file in "${VCAN_SCENARIOS_DIR:-$HERE/scenarios}"/[0-9][0-9]-*.sh; do
    [[ -e "$file" ]] || continue
    name="$(basename "$file" .sh)"
    matches_filter "$name" || continue
    dir="$RESULTS/$name"
    mkdir -p "$dir"
    echo "=== $name"
    t0="$(date +%s.%N)"
    rc=0
    # shellcheck disable=SC2016 # $1 and $2 are expanded by the inner bash
    SCENARIO_NAME="$name" SCENARIO_DIR="$dir" tee_wait "$dir/scenario.log" \
        timeout -k 10 "$VCAN_SCENARIO_TIMEOUT_S" \
        bash -c 'set -euo pipefail; source "$1"; source "$2"; if declare -F live >/dev/null; then run_scenario; fi' _ "$HERE/lib.sh" "$file" || rc=$?
    secs="$(awk -v t0="$t0" -v t="$(date +%s.%N)" 'BEGIN { printf "%.1f", t - t0 }')"
    if ((rc == 0)); then
        result=PASS
    else
        result=FAIL
        failed=$((failed + 1))
        if ((rc == 124 || rc == 137)); then
            echo "$name: killed after VCAN_SCENARIO_TIMEOUT_S=${VCAN_SCENARIO_TIMEOUT_S}s" | tee -a "$dir/scenario.log"
        fi
    fi
    ran=$((ran + 1))
    echo "$name $result $secs" >>"$RESULTS/summary.txt"
    echo "=== $name: $result (${secs}s, status $rc)"
done

if ((ran == 0)); then
    echo "error: no scenario matched '${VCAN_ONLY:-}'" >&2
    exit 4
fi
((failed == 0)) || exit 1
exit 0
