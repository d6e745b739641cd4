#!/bin/sh
# install.sh: put sheetpiler on a machine (or into a staging tree): the two
# binaries, the default configuration under /etc/sheetpiler, the systemd units
# and the systemd-networkd files.
#
#   systemd/install.sh [--bin-dir DIR] [--config-dir DIR] [--bench]
#
# Settings, from the environment (make-style, e.g. `PREFIX=/usr systemd/install.sh`):
#   DESTDIR     staging root prepended to every installed path (default: empty)
#   PREFIX      installation prefix (default: /usr/local)
#   BINDIR      binaries (default: $PREFIX/bin)
#   SYSCONFDIR  configuration root (default: /etc); configs go to $SYSCONFDIR/sheetpiler
#   UNITDIR     systemd units (default: $PREFIX/lib/systemd/system)
#   NETWORKDIR  systemd-networkd files (default: $PREFIX/lib/systemd/network)
#   BIN_DIR     same as --bin-dir
#
# Options:
#   --bin-dir DIR     take prebuilt sheetpilerd and sheetpiler-plant from DIR; without
#                     it the script runs `cargo build --release` first. Build as your
#                     own user and install as root with --bin-dir target/release, so
#                     cargo never runs as root.
#   --config-dir DIR  take the default sheetpilerd.toml and plant.toml from DIR
#                     (default: config/ of this source tree)
#   --bench           also install 80-vcan0.netdev and 80-vcan0.network, which create
#                     and bring up the virtual bus vcan0 for the bench simulation.
#                     Leave it off on a machine.
#
# The units are generated from systemd/*.service.in with BINDIR and SYSCONFDIR
# substituted, so their ExecStart= always names the installed binaries; DESTDIR
# is never part of what is written into them. An existing configuration file
# that differs from the default is kept, and the default is written beside it
# as FILE.new. The script does not touch the running system: reload and enable
# with systemctl afterwards (see docs-deploy.md).

set -eu

usage() {
    sed -n '2,/^$/s/^# \{0,1\}//p' "$0" >&2
    exit "$1"
}

die() {
    echo "install.sh: $*" >&2
    exit 1
}

src_dir=$(CDPATH='' cd -- "$(dirname -- "$0")" && pwd)
repo_dir=$(dirname -- "$src_dir")

bin_dir=${BIN_DIR:-}
config_dir=$repo_dir/config
bench=no
while [ $# -gt 0 ]; do
    case $1 in
        --bin-dir) [ $# -ge 2 ] || die "--bin-dir needs a directory"; bin_dir=$2; shift 2 ;;
        --bin-dir=*) bin_dir=${1#--bin-dir=}; shift ;;
        --config-dir) [ $# -ge 2 ] || die "--config-dir needs a directory"; config_dir=$2; shift 2 ;;
        --config-dir=*) config_dir=${1#--config-dir=}; shift ;;
        --bench) bench=yes; shift ;;
        -h|--help) usage 0 ;;
        *) echo "install.sh: unknown argument: $1" >&2; usage 2 ;;
    esac
done

DESTDIR=${DESTDIR:-}
PREFIX=${PREFIX:-/usr/local}
BINDIR=${BINDIR:-$PREFIX/bin}
SYSCONFDIR=${SYSCONFDIR:-/etc}
UNITDIR=${UNITDIR:-$PREFIX/lib/systemd/system}
NETWORKDIR=${NETWORKDIR:-$PREFIX/lib/systemd/network}

# The paths go into unit files and a sed expression: absolute, and free of
# whitespace, '%' (a unit-file specifier) and sed/shell metacharacters.
for var in PREFIX BINDIR SYSCONFDIR UNITDIR NETWORKDIR; do
    eval "value=\$$var"
    case $value in
        /*) ;;
        *) die "$var must be an absolute path, not '$value'" ;;
    esac
    case $value in
        *[!A-Za-z0-9._/+-]*) die "$var may contain only letters, digits and . _ / + -, not '$value'" ;;
    esac
done

if [ -z "$bin_dir" ]; then
    if [ "$(id -u)" -eq 0 ]; then
        echo "install.sh: building as root; prefer 'cargo build --release' as your user and --bin-dir target/release" >&2
    fi
    (cd "$repo_dir" && cargo build --release --locked --bins)
    bin_dir=${CARGO_TARGET_DIR:-$repo_dir/target}/release
fi
for bin in sheetpilerd sheetpiler-plant; do
    [ -x "$bin_dir/$bin" ] || die "no executable $bin in $bin_dir"
done
for cfg in sheetpilerd.toml plant.toml; do
    [ -f "$config_dir/$cfg" ] || die "no default configuration $cfg in $config_dir"
done

# install_config SRC DEST: install a default configuration without overwriting
# one a person has edited.
install_config() {
    if [ -e "$2" ] && ! cmp -s "$1" "$2"; then
        install -m 0644 "$1" "$2.new"
        echo "install.sh: kept the existing $2; the new default is $2.new" >&2
    else
        install -m 0644 "$1" "$2"
    fi
}

# install_unit TEMPLATE DEST: generate a unit with the installed paths in it.
install_unit() {
    tmp=$(mktemp)
    sed -e "s|@BINDIR@|$BINDIR|g" -e "s|@SYSCONFDIR@|$SYSCONFDIR|g" "$1" >"$tmp"
    if grep -q '@[A-Z]*@' "$tmp"; then
        rm -f "$tmp"
        die "unsubstituted placeholder left in $1"
    fi
    install -m 0644 "$tmp" "$2"
    rm -f "$tmp"
}

install -d -m 0755 "$DESTDIR$BINDIR" "$DESTDIR$UNITDIR" "$DESTDIR$NETWORKDIR" \
    "$DESTDIR$SYSCONFDIR/sheetpiler"

install -m 0755 "$bin_dir/sheetpilerd" "$bin_dir/sheetpiler-plant" "$DESTDIR$BINDIR/"

install_config "$config_dir/sheetpilerd.toml" "$DESTDIR$SYSCONFDIR/sheetpiler/sheetpilerd.toml"
install_config "$config_dir/plant.toml" "$DESTDIR$SYSCONFDIR/sheetpiler/plant.toml"

install_unit "$src_dir/sheetpilerd@.service.in" "$DESTDIR$UNITDIR/sheetpilerd@.service"
install_unit "$src_dir/sheetpiler-plant@.service.in" "$DESTDIR$UNITDIR/sheetpiler-plant@.service"

install -m 0644 "$src_dir/80-can0.network" "$DESTDIR$NETWORKDIR/"
if [ "$bench" = yes ]; then
    install -m 0644 "$src_dir/80-vcan0.netdev" "$src_dir/80-vcan0.network" "$DESTDIR$NETWORKDIR/"
fi

echo "install.sh: installed into ${DESTDIR:-/} (PREFIX=$PREFIX, SYSCONFDIR=$SYSCONFDIR)"
