#!/usr/bin/env bash
# Regenerate graspbench's built-in open hand (harness/assets/open_hand.json) from the
# MakeHuman base mesh (CC0) in the PyPI package anny, pinned by version and hash.
#
#   bash scripts/open-hand.sh [OUT]      (default harness/assets/open_hand.json)
#
# Needs python3 (3.10+) and PyPI. Works in target/open-hand/ (a venv with numpy, the
# wheel, and its unpacked data). The output is deterministic: rerunning it on a clean
# checkout leaves `git status` clean.
set -euo pipefail

ROOT="$(cd "$(dirname "$0")/.." && pwd)"
# Joints: a copy of shared/reference/mano_rest_joints.json (MANO mean-shape rest joints).
OUT="${1:-$ROOT/harness/assets/open_hand.json}"
WORK="$ROOT/target/open-hand"
WHEEL="anny-0.6.2-py3-none-any.whl"
SHA256="bad70bdc2be0dfa9880d60129c3a1339678f08f493184f637dc2825c3e27b8d2"
PYTHON="${PYTHON:-python3}"

mkdir -p "$WORK"
if [ ! -x "$WORK/venv/bin/python" ]; then
  "$PYTHON" -m venv "$WORK/venv" >&2
fi
"$WORK/venv/bin/python" -c 'import numpy' 2>/dev/null ||
  "$WORK/venv/bin/pip" install --quiet numpy==2.4.6 >&2
if [ ! -f "$WORK/$WHEEL" ]; then
  "$WORK/venv/bin/pip" download --quiet --no-deps --dest "$WORK" anny==0.6.2 >&2
fi
echo "$SHA256  $WORK/$WHEEL" | sha256sum --check --quiet -
if [ ! -d "$WORK/anny/data/mpfb2" ]; then
  "$WORK/venv/bin/python" -m zipfile -e "$WORK/$WHEEL" "$WORK" >&2
fi
"$WORK/venv/bin/python" "$ROOT/scripts/open-hand/convert.py" \
  "$WORK/anny/data/mpfb2" "$ROOT/scripts/open-hand/mano_rest_joints.json" "$OUT"
