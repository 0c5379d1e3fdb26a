#!/usr/bin/env bash
# Remakes the shipped small G-HOP prior (ghop/assets/prior-small.*) from nothing:
# heuristic grasps on the built-in primitives and the 78 YCB objects, scored under
# `grasptta`, the good ones (in contact, <= 1 cm deep, held) turned into interaction
# grids, then `graspbench ghop train`. About 1.5 h on 2 cores; see
# ghop/assets/prior-small.md for what the shipped run measured.
# Usage: scripts/train-prior.sh [WORK_DIR]   (default: ./prior-work)
set -euo pipefail
cd "$(dirname "$0")/.."
work="${1:-prior-work}"
mkdir -p "$work"
cargo build --release
gb="$PWD/target/release/graspbench"
cd "$work"
"$gb" data fetch ycb
# set, grasps per object, seed
for run in "primitives 12 1" "ycb 12 1" "ycb 24 2"; do
    set -- $run
    name="$1-$3"
    "$gb" generate --method heuristic --objects "builtin:$1" -n "$2" --seed "$3" --out "grasps-$name.jsonl"
    "$gb" eval --objects "builtin:$1" --grasps "grasps-$name.jsonl" --protocol grasptta --out "eval-$name"
done
"$gb" ghop dataset \
    --objects builtin:primitives --objects builtin:ycb --objects builtin:ycb \
    --grasps grasps-primitives-1.jsonl --grasps grasps-ycb-1.jsonl --grasps grasps-ycb-2.jsonl \
    --results eval-primitives-1 --results eval-ycb-1 --results eval-ycb-2 \
    --out grids.safetensors
"$gb" ghop train --data grids.safetensors --config small --out prior-small.safetensors \
    --steps 320 --batch 6 --lr 1e-3 --seed 0 --save-every 20
echo "prior: $work/prior-small.safetensors (+ .config.json, .loss.png); copy both into ghop/assets/ to ship"
