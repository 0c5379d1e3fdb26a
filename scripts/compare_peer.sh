#!/usr/bin/env bash
# Times the whole `grasptta` protocol (depth, volume, contact, drop test) in graspbench
# and in the Python peer (shared/peer) on the same cases, side by side, and prints the
# per-grasp ratio. Default cases: the parity fixture; the calibration set
# (scripts/calibration_set.py OUT --no-peer) is the real-mesh benchmark:
#
#   bash scripts/compare_peer.sh [MANIFEST GRASPS] [REPEAT]
#   PEER_SAMPLE=40 bash scripts/compare_peer.sh /tmp/calib/objects.toml /tmp/calib/grasps.jsonl 3
#
# graspbench runs the cases REPEAT times (default 20, distinct ids) on 1 and 2 threads
# with the convex decompositions cached (a first, cold run is timed too); the peer runs
# each case once, as its authors' scripts do (a fresh VHACD per grasp). PEER_SAMPLE=K
# times the peer on K cases drawn by seed 0 (it takes seconds per grasp).
set -euo pipefail
cd "$(dirname "$0")/.."
MANIFEST="${1:-tests/fixtures/parity/objects.toml}"
GRASPS="${2:-tests/fixtures/parity/grasps.jsonl}"
REPEAT="${3:-20}"
PEER="${GRASPBENCH_PEER:-../shared/peer/reference_metrics.py}"
PY=$(bash scripts/peer-venv.sh)
cargo build --release -q
BIN=target/release/graspbench
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
"$PY" scripts/peer_cases.py "$MANIFEST" "$GRASPS" "$TMP" "$REPEAT"
N=$(grep -c . "$GRASPS")
NPEER=$N
if [ -n "${PEER_SAMPLE:-}" ] && [ "$PEER_SAMPLE" -lt "$N" ]; then
  "$PY" - "$TMP/cases.json" "$PEER_SAMPLE" <<'PYEOF'
import json, random, sys
cases = json.load(open(sys.argv[1]))
keep = sorted(random.Random(0).sample(range(len(cases)), int(sys.argv[2])))
json.dump([cases[i] for i in keep], open(sys.argv[1], "w"))
PYEOF
  NPEER=$PEER_SAMPLE
fi
MANY="$TMP/grasps-x$REPEAT.jsonl"
M=$((N * REPEAT))
now() { date +%s.%N; }

t0=$(now)
"$PY" "$PEER" "$TMP/cases.json" > "$TMP/peer.jsonl"
t1=$(now)
peer="$t0 $t1"

export GRASPBENCH_CACHE="$TMP/cache"
run() { # OUT GRASPS THREADS
  local a b; a=$(now); "$BIN" eval --protocol grasptta --objects "$MANIFEST" --grasps "$2" --out "$TMP/$1" --threads "$3" > /dev/null; b=$(now); echo "$a $b"
}
cold=$(run cold "$GRASPS" 1)
one=$(run t1 "$MANY" 1)
two=$(run t2 "$MANY" 2)
cmp -s "$TMP/t1/grasps.csv" "$TMP/t2/grasps.csv" && same=yes || same=NO

"$PY" - "$TMP/peer.jsonl" "$N" "$M" "$peer" "$cold" "$one" "$two" "$same" "$GRASPS" "$NPEER" <<'PYEOF'
import json, sys
path, n, m, npeer = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[10])
span = lambda s: (lambda a, b: float(b) - float(a))(*s.split())
peer, cold, one, two = span(sys.argv[4]) / npeer, span(sys.argv[5]) / n, span(sys.argv[6]) / m, span(sys.argv[7]) / m
print(f"grasptta protocol, {n} cases ({sys.argv[9]}); the peer on {npeer} of them")
print(f"{'':46} ms/grasp")
print(f"{'peer (trimesh + pybullet), one process':46} {peer * 1e3:9.1f}")
print(f"{'graspbench, 1 thread, cold cache, one pass':46} {cold * 1e3:9.2f}")
print(f"{f'graspbench, 1 thread, {m} grasps':46} {one * 1e3:9.2f}")
print(f"{f'graspbench, 2 threads, {m} grasps':46} {two * 1e3:9.2f}")
print(f"speed-up over the peer: {peer / cold:.0f}x cold, {peer / one:.0f}x warm on 1 thread, {peer / two:.0f}x on 2; "
      f"2-thread scaling {one / two:.2f}x; same CSV on 1 and 2 threads: {sys.argv[8]}")
rows = [json.loads(l) for l in open(path)]
keys = ["depth", "volume", "contact", "sim"]
print("peer seconds per grasp by figure: " + ", ".join(
    f"{k} {sum(r['seconds'].get(k, 0) for r in rows) / len(rows):.3f}" for k in keys))
PYEOF
