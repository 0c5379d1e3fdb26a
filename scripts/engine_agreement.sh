#!/usr/bin/env bash
# Engine agreement: the same grasps scored under `grasptta` (legacy static drop) and
# `strict` (articulated squeeze) on rapier and on MuJoCo, side by side, with the
# held rate of each engine per method and the grasps whose verdicts differ.
#
#   bash scripts/engine_agreement.sh [OUT]     (default /tmp/engine-agreement)
#
# Grasps, all drawn by seed 0 and none filtered: the demo's (wrap, pinch, touch, miss,
# ... plus heuristic, random and ghop on the primitives) and, on the HO3D objects
# (YCB meshes, `graspbench data fetch ycb`), heuristic x8, random x8 and ghop x1 per
# object (100 SDS iterations and a 10 x 2 ranking: G-HOP's full 500 take ~80 s of a
# core per grasp). Needs a build with MuJoCo:
#   eval "$(bash scripts/mujoco.sh)" && cargo build --release --features mujoco
# Timings: each eval runs on one thread (--threads 1), so the per-grasp times in the
# table compare the engines on one core.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN="${BIN:-target/release/graspbench}"
OUT="${1:-/tmp/engine-agreement}"
mkdir -p "$OUT"
"$BIN" demo --out "$OUT/demo" > /dev/null
cp "$OUT/demo/grasps.jsonl" "$OUT/primitives.jsonl"
: > "$OUT/ho3d.jsonl"
for spec in heuristic:8 random:8 ghop:1; do
    "$BIN" generate --method "${spec%%:*}" --objects builtin:ho3d -n "${spec##*:}" --seed 0 \
        --ghop-iterations 100 --rank-steps 10 --rank-draws 2 \
        --out "$OUT/ho3d-${spec%%:*}.jsonl" 2> /dev/null
    cat "$OUT/ho3d-${spec%%:*}.jsonl" >> "$OUT/ho3d.jsonl"
done
for set in primitives ho3d; do
    for protocol in grasptta strict; do
        for engine in rapier mujoco; do
            dir="$OUT/$set-$protocol-$engine"
            rm -rf "$dir"
            start=$(date +%s.%N)
            "$BIN" eval --objects "builtin:$set" --grasps "$OUT/$set.jsonl" --protocol "$protocol" \
                --engine "$engine" --threads 1 --out "$dir" > /dev/null 2>&1
            end=$(date +%s.%N)
            n=$(grep -c . "$OUT/$set.jsonl")
            echo "$set $protocol $engine: $n grasps in $(echo "$end - $start" | bc) s ($(echo "scale=1; 1000 * ($end - $start) / $n" | bc) ms per grasp, one thread, decompositions cached)"
        done
        echo
        echo "### $set, $protocol"
        python3 scripts/engine_agreement.py "$OUT/$set-$protocol-rapier" "$OUT/$set-$protocol-mujoco" --list 12
        echo
    done
done
