#!/usr/bin/env python3
"""Draw the `grasptta` calibration set and score every grasp with the Python peer.

Nothing is chosen by hand and nothing is filtered on whether graspbench and the peer
agree: the objects are drawn by seed from the YCB set and the pybullet random objects
(`graspbench data fetch`), the hands are the built-in open hand posed by graspbench's
`heuristic` planner and `random` baseline, and each heuristic grasp gets one perturbed
copy (the object moved 0-2 cm towards the hand and turned up to 5 degrees about its
vertex mean). Every hand is exported as an open mesh hand (as GraspTTA scores MANO's
open mesh), so graspbench and the peer read the same triangles.

    bash scripts/peer-venv.sh
    target/peer-venv/bin/python scripts/calibration_set.py OUT [--seed 0]

Writes OUT/objects.toml (absolute mesh paths into the data folder), OUT/hands/*.obj,
OUT/grasps.jsonl (mesh-hand records), and, unless --no-peer, OUT/peer.jsonl: the
peer's figures for every record, in order (shared/peer/reference_metrics.py; --peer
PATH or $GRASPBENCH_PEER). About 1-2 s of peer time per grasp.
"""
import argparse
import json
import os
import subprocess
import sys
import tomllib

import numpy as np
import trimesh

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, ".."))
DEFAULT_PEER = os.path.join(ROOT, "..", "shared", "peer", "reference_metrics.py")


def data_dir():
    if os.environ.get("GRASPBENCH_DATA"):
        return os.environ["GRASPBENCH_DATA"]
    if os.environ.get("GRASPBENCH_CACHE"):
        return os.path.join(os.environ["GRASPBENCH_CACHE"], "data")
    return os.path.expanduser("~/.cache/graspbench/data")


def manifest(path):
    with open(path, "rb") as f:
        m = tomllib.load(f)
    base = os.path.dirname(os.path.abspath(path))
    for o in m["object"]:
        o["mesh"] = os.path.join(base, o["mesh"])
    return m["object"]


def run(cmd):
    subprocess.run(cmd, check=True, stdout=sys.stderr)


def toml_str(s):
    return json.dumps(s)  # a TOML basic string is a JSON string for these characters


def rotation(axis, angle):
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ycb", type=int, default=14, help="YCB objects drawn")
    ap.add_argument("--pybullet", type=int, default=8, help="pybullet random objects drawn")
    ap.add_argument("--heuristic", type=int, default=6, help="heuristic grasps per object")
    ap.add_argument("--random", type=int, default=3, help="random grasps per object")
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "graspbench"))
    ap.add_argument("--peer", default=os.environ.get("GRASPBENCH_PEER", DEFAULT_PEER))
    ap.add_argument("--no-peer", action="store_true")
    a = ap.parse_args()
    out = os.path.abspath(a.out)
    os.makedirs(os.path.join(out, "hands"), exist_ok=True)
    rng = np.random.default_rng(a.seed)

    run([a.bin, "data", "fetch", "ycb", "pybullet-random"])
    data = data_dir()
    ycb = manifest(os.path.join(data, "ycb", "manifest.toml"))
    pyb = manifest(os.path.join(data, "pybullet-random", "manifest.toml"))
    drawn = [ycb[i] for i in sorted(rng.choice(len(ycb), a.ycb, replace=False))]
    drawn += [pyb[i] for i in sorted(rng.choice(len(pyb), a.pybullet, replace=False))]
    objects = os.path.join(out, "objects.toml")
    with open(objects, "w") as f:
        f.write(f'name = "calibration-seed{a.seed}"\n')
        for o in drawn:
            f.write(f"\n[[object]]\nid = {toml_str(o['id'])}\nmesh = {toml_str(o['mesh'])}\n")
            f.write(f"scale = {float(o.get('scale', 1.0))!r}\n")
    by_id = {o["id"]: o for o in drawn}

    sources = []
    for method, n in [("heuristic", a.heuristic), ("random", a.random)]:
        src = os.path.join(out, f"source-{method}.jsonl")
        if os.path.exists(src):
            os.remove(src)
        run([a.bin, "generate", "--method", method, "--objects", objects, "-n", str(n),
             "--seed", str(a.seed), "--out", src, "--threads", "2"])
        sources += [(method, src, json.loads(l)) for l in open(src) if l.strip()]

    meshes = {}
    records = []
    for method, src, r in sources:
        name = r["id"].replace("/", "_")
        hand = os.path.join(out, "hands", f"{name}.obj")
        if not os.path.exists(hand):
            run([a.bin, "hand", "export", "--pose", src, "--id", r["id"], "--open", "--out", hand])
        pose = r.get("object_pose") or {"rotation": np.eye(3).tolist(), "translation": [0, 0, 0]}
        base = {"schema": "graspbench.grasp/v1", "object": r["object"],
                "hand": {"model": "mesh", "path": f"hands/{name}.obj"}}
        records.append(dict(base, id=f"{method}/{r['id']}", method=method, object_pose=pose))
        if method != "heuristic":
            continue
        # The perturbed copy: the object moved towards the hand's vertex mean by 0-2 cm
        # and turned about its own (posed) vertex mean.
        o = by_id[r["object"]]
        if o["id"] not in meshes:
            m = trimesh.load(o["mesh"], process=False, force="mesh")
            meshes[o["id"]] = np.asarray(m.vertices) * float(o.get("scale", 1.0))
        R, t = np.array(pose["rotation"], dtype=float), np.array(pose["translation"], dtype=float)
        centre = meshes[o["id"]].mean(0) @ R.T + t
        hv = np.asarray(trimesh.load(hand, process=False, force="mesh").vertices)
        towards = hv.mean(0) - centre
        towards /= np.linalg.norm(towards)
        depth = rng.uniform(0.0, 0.02)
        turn = rotation(rng.normal(size=3), np.radians(rng.uniform(0.0, 5.0)))
        # x' = turn (R x + t - c) + c + depth * towards
        R2 = turn @ R
        t2 = turn @ (t - centre) + centre + depth * towards
        records.append(dict(base, id=f"perturbed/{r['id']}", method="heuristic-perturbed",
                            object_pose={"rotation": R2.tolist(), "translation": t2.tolist()},
                            meta={"moved_m": depth}))
    with open(os.path.join(out, "grasps.jsonl"), "w") as f:
        for r in records:
            f.write(json.dumps(r) + "\n")
    print(f"{len(records)} grasps on {len(drawn)} objects in {out}", file=sys.stderr)
    if a.no_peer:
        return
    cases = os.path.join(out, "peer-cases")
    run([sys.executable, os.path.join(HERE, "peer_cases.py"), objects,
         os.path.join(out, "grasps.jsonl"), cases, "1"])
    with open(os.path.join(out, "peer.jsonl"), "w") as f:
        subprocess.run([sys.executable, a.peer, os.path.join(cases, "cases.json")], check=True,
                       stdout=f)


if __name__ == "__main__":
    main()
