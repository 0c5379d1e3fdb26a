#!/usr/bin/env python3
"""Run the original ray test, GraspTTA's `batch_mesh_contains_points` (torch, CPU,
float32 as its `metric/penetration.py` calls it), on the peer's cases, and print per
case the number of hand vertices it finds inside the object and GraspTTA's max depth
(trimesh's closest point over those vertices). graspbench ships no copy of that code:
point --contactutils at `metric/contactutils.py` of your GraspTTA checkout.

    python ray_reference.py --contactutils GraspTTA/metric/contactutils.py cases.json > rays.jsonl

cases.json is what scripts/peer_cases.py writes (hand mesh and posed object mesh per
case, metres, one frame). Needs torch, numpy and trimesh. Points go through the
original function 256 at a time (it is per point; all of them at once needs ~10 GB on
a 16k-face mesh).
"""
import argparse
import importlib.util
import json
import os
import sys

import numpy as np
import torch
import trimesh


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("cases")
    ap.add_argument("--contactutils", required=True)
    ap.add_argument("--chunk", type=int, default=256)
    a = ap.parse_args()
    spec = importlib.util.spec_from_file_location("contactutils", a.contactutils)
    cu = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cu)
    torch.set_num_threads(1)
    base = os.path.dirname(os.path.abspath(a.cases))
    for case in json.load(open(a.cases)):
        hand = trimesh.load(os.path.join(base, case["hand_mesh"]), process=False, force="mesh")
        obj = trimesh.load(os.path.join(base, case["object_mesh"]), process=False, force="mesh")
        hv = np.asarray(hand.vertices)
        tris = torch.from_numpy(np.asarray(obj.vertices)[np.asarray(obj.faces)])[None].float()
        inside = np.zeros(len(hv), dtype=bool)
        with torch.no_grad():
            for s in range(0, len(hv), a.chunk):
                pts = torch.from_numpy(hv[s:s + a.chunk][None]).float()
                exterior = cu.batch_mesh_contains_points(pts, tris)
                inside[s:s + a.chunk] = ~exterior.squeeze(0).numpy().astype(bool)
        depth = 0.0
        if inside.any():
            _, d, _ = trimesh.proximity.closest_point(obj, hv[inside])
            depth = float(d.max())
        print(json.dumps({"id": case["id"], "n_inside": int(inside.sum()),
                          "max_depth_cm": depth * 100}), flush=True)


if __name__ == "__main__":
    sys.exit(main())
