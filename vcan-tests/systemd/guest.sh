#!/usr/bin/env bash
# The systemd suite inside its VM (started by `vcan-tests/run --systemd` as vng's command,
# from the serial console service of the booted guest): waits for systemd to finish the
# boot, installs sheetpiler with systemd/install.sh as a user would (--bench: vcan0 by
# networkd), waits for networkd to bring vcan0 up, then runs the scenarios of
# vcan-tests/systemd/scenarios with the vcan suite's scenarios.sh.
#
# Usage: guest.sh RESULTS_DIR
set -euo pipefail
RESULTS="$1"
# shellcheck source=/dev/null
source "$RESULTS/run.env"
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)"
# shellcheck source=vcan-tests/config.sh
source "$HERE/../config.sh"

setup() {
    echo "pid 1: $(ps -o comm= -p 1)"
    echo "system state after boot: $(systemctl is-system-running --wait || true)"
    systemctl --failed --no-legend --plain --no-pager
    # virtme-ng-init, started after journald, mounts fresh file systems over parts of the
    # tree journald writes to: restart it so that journalctl reads what it writes.
    systemctl restart systemd-journald
    # /var/lib/private (DynamicUser='s state directories) comes out of the image as 0777, and
    # systemd refuses to use it (status 238/STATE_DIRECTORY); on an installed system
    # systemd-tmpfiles creates it 0700.
    if [[ -d /var/lib/private ]]; then
        ls -ld /var/lib/private
        chmod 0700 /var/lib/private
    fi
    "$VCAN_REPO/systemd/install.sh" --bin-dir "$VCAN_BIN_DIR" --bench
    systemctl daemon-reload
    networkctl reload
    local i
    for ((i = 0; i < VCAN_READY_TIMEOUT_S * 10; i++)); do
        ip link show dev "$VCAN_IFACE" 2>/dev/null | grep -q '[<,]UP[,>]' && break
        sleep 0.1
    done
    networkctl status --no-pager "$VCAN_IFACE" || true
    journalctl --no-pager -n 3 -u systemd-networkd
    echo "uptime at the end of the setup: $(cut -d' ' -f1 /proc/uptime) s"
}
setup >"$RESULTS/setup.log" 2>&1 || echo "guest.sh: the setup failed; see setup.log" >&2
exec bash "$VCAN_REPO/vcan-tests/scenarios.sh" "$RESULTS"
