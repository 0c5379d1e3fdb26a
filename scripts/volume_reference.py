#!/usr/bin/env python3
"""The original intersection volume on the peer's cases: GraspTTA's `intersect_vox`
(metric/intersect.py) at pitch 5 mm, i.e. `hand.contains(obj.voxelized(pitch).points)`
with trimesh's own `contains` (the hand's bounding box, then a ray both ways along
trimesh's default direction; points whose two rays disagree and both hit something
are retried along a random direction). PROTOCOLS.md, and so the peer, count every
surface voxel centre by one parity ray instead; this script measures what that
changes.

    python volume_reference.py cases.json > volumes.jsonl

Prints per case `volume_cm3` (the original), `n_voxels` (surface voxel centres) and
`n_in_box` (those inside the hand's bounding box; the original tests only these).
trimesh draws its retry direction from an unseeded generator; this script seeds it
with 0 per case so that its output repeats.
"""
import json
import os
import sys

import numpy as np
import trimesh


def main():
    cases_path = sys.argv[1]
    pitch = 0.005
    base = os.path.dirname(os.path.abspath(cases_path))
    for case in json.load(open(cases_path)):
        trimesh.util.random_generator = lambda seed=None: np.random.default_rng(0)
        hand = trimesh.load(os.path.join(base, case["hand_mesh"]), process=False, force="mesh")
        obj = trimesh.load(os.path.join(base, case["object_mesh"]), process=False, force="mesh")
        points = obj.voxelized(pitch=pitch).points
        inside = hand.contains(points)
        lo, hi = hand.bounds
        in_box = ((points > lo) & (points < hi)).all(axis=1)
        out = {"id": case["id"], "volume_cm3": float(inside.sum() * pitch ** 3 * 1e6),
               "n_voxels": int(len(points)), "n_in_box": int(in_box.sum())}
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
