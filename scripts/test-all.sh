#!/usr/bin/env bash
# Runs every test of the project: formatting, lints, `cargo test` (unit, property, black-box,
# doc tests, the cantools and canmatrix cross-checks and the systemd unit checks), the vcan
# suite (the real binaries on a SocketCAN interface, in a VM where the kernel has no CAN) and
# the systemd suite (the installed units under systemd as PID 1, in a VM of its own).
#
# On a fresh machine, as root, it installs what it needs (Debian packages, and cantools,
# canmatrix and virtme-ng pinned in a private venv under target/); as another user it says
# what to install.
set -euo pipefail
cd "$(dirname "$0")/.."

say() { printf '\n== %s\n' "$*"; }
as_root() { [ "$(id -u)" -eq 0 ]; }
export DEBIAN_FRONTEND=noninteractive

apt_updated=0
need_apt() { # need_apt COMMAND PACKAGE
    command -v "$1" >/dev/null 2>&1 && return 0
    if as_root; then
        say "installing $2 (for $1)"
        if [ "$apt_updated" -eq 0 ]; then apt-get update -q; apt_updated=1; fi
        apt-get install -y -q --no-install-recommends "$2"
    else
        echo "missing $1: run 'sudo apt-get install $2' (or run this script as root)" >&2
        exit 2
    fi
}

need_apt systemd-analyze systemd
need_apt python3 python3
# tmux for the monitor's black-box test (tests/monitor_tmux.rs skips, saying so, without it).
if as_root; then
    need_apt tmux tmux
elif ! command -v tmux >/dev/null 2>&1; then
    echo "missing tmux: the monitor's tmux test will be skipped (sudo apt-get install tmux)" >&2
fi

# cantools and canmatrix for the DBC cross-checks, in the same private venv the vcan suite
# uses.
VENV="${VCAN_VENV:-target/vcan-venv}"
CANTOOLS_VERSION="${VCAN_CANTOOLS_VERSION:-45.1.0}"
CANMATRIX_VERSION=1.3.3
if ! "$VENV/bin/python3" -c "import cantools, canmatrix" 2>/dev/null; then
    if ! python3 -c 'import venv, ensurepip' 2>/dev/null; then
        if as_root; then
            [ "$apt_updated" -eq 0 ] && { apt-get update -q; apt_updated=1; }
            apt-get install -y -q --no-install-recommends python3-venv
        else
            echo "missing python3-venv: run 'sudo apt-get install python3-venv'" >&2
            exit 2
        fi
    fi
    say "installing cantools $CANTOOLS_VERSION and canmatrix $CANMATRIX_VERSION into $VENV"
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q "cantools==$CANTOOLS_VERSION" "canmatrix==$CANMATRIX_VERSION"
fi
export PATH="$PWD/$VENV/bin:$PATH"

say "cargo fmt --check"
cargo fmt --all -- --check

say "cargo clippy --workspace --all-targets -- -D warnings"
cargo clippy --locked --workspace --all-targets -- -D warnings

say "crate boundaries"
# The pure core links no runtime, bus or plotting crate (the workspace keeps it so; this
# says so in CI), and the cab build of the daemon leaves the plant model and plotters out.
core_tree="$(cargo tree --locked -p sheetpiler-core -e normal,build --prefix none)"
if grep -E '^(tokio|socketcan|plotters|tracing|libc) ' <<<"$core_tree"; then
    echo "sheetpiler-core must not depend on the crates above" >&2
    exit 1
fi
cab_tree="$(cargo tree --locked -p sheetpiler --no-default-features -e normal --prefix none)"
if grep -E '^(sheetpiler-plant|plotters|rand_distr) ' <<<"$cab_tree"; then
    echo "the cab build of sheetpilerd (--no-default-features) must not link the plant model" >&2
    exit 1
fi
cargo clippy --locked -p sheetpiler --no-default-features --bin sheetpilerd -- -D warnings
echo "core: $(wc -l <<<"$core_tree") crates, none of tokio/socketcan/plotters; cab build without the plant"

say "cargo test --workspace"
cargo test --locked --workspace

say "vcan suite"
# The debug binaries cargo test has just built are the ones tested (vcan-tests/run).
export VCAN_BINARIES_BUILT=1
vcan-tests/run

# The systemd suite: the units installed by systemd/install.sh and started by systemd as PID 1
# in a small Debian root file system (vcan-tests/systemd/README.md). Here it installs the dev
# binaries the vcan suite just tested (the same code; a second, release build would add
# minutes on two cores); `vcan-tests/run --systemd` alone installs the release build.
say "systemd suite"
VCAN_PROFILE="${VCAN_PROFILE:-debug}" vcan-tests/run --systemd
