#!/bin/sh
# Regenerates the robustness study of docs/robustness.md: the nominal stroke (seeds 1-40)
# and the matrix of plant variants (default 500) for the four laws and ours with the
# pressure feedback, with their CSVs, CDF plots and printed distributions under
# docs/robustness/.
#
#   scripts/robustness-study.sh [VARIANTS]        (release build; about 1 s of CPU per case)
set -eu
variants="${1:-500}"
cd "$(dirname "$0")/.."
cargo build --release --bin sheetpilerd
bin=target/release/sheetpilerd
out=docs/robustness
mkdir -p "$out"
"$bin" matrix --nominal --variants 40 --seed 1 --law ours,pid,semiauto,manual,ours-pressure \
    --out "$out/nominal" --worst 3 | tee "$out/nominal.txt"
"$bin" matrix --variants "$variants" --seed 1 --law ours,pid,semiauto,manual,ours-pressure \
    --out "$out/matrix" --worst 5 | tee "$out/matrix.txt"
