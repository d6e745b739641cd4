#!/usr/bin/env bash
# Checks that every frame of a candump -L log decodes with a DBC.
#
# Usage: dbc-check.sh PYTHON DBC LOG
#   PYTHON  a python3 with cantools
# Writes LOG's frames decoded to LOG with .decoded for .log; prints the frames that
# do not decode and exits 1 if there is any, 0 otherwise (2 on a usage error).
#
# A frame is good when cantools names its message: "... :: Name(...)". Anything else
# fails: "Unknown frame id", "Wrong data size" (cantools exits 0 on both, hence the
# check of its output) or a line it could not parse.
set -euo pipefail

if [[ $# -ne 3 || ! -f "$2" || ! -f "$3" ]]; then
    echo "usage: $0 PYTHON DBC LOG (DBC and LOG existing files)" >&2
    exit 2
fi
py="$1" dbc="$2" log="$3"
out="${log%.log}.decoded"
"$py" -m cantools decode --single-line "$dbc" <"$log" >"$out"

good=' :: [A-Za-z_][A-Za-z0-9_]*\('
n_in="$(wc -l <"$log")"
n_good="$(grep -cE "$good" "$out" || true)"
if [[ "$n_good" != "$n_in" ]]; then
    echo "$log: $((n_in - n_good)) of $n_in frames do not decode with $dbc:"
    grep -vE "$good" "$out" | head -n 20
    exit 1
fi
