#!/usr/bin/env python3
"""Draw the committed test fixture from the calibration set: by seed, one YCB object and
one pybullet random object, and every grasp of both with the peer's figures. Nothing
is chosen on whether graspbench agrees.

    python scripts/calibration_fixture.py CALIB tests/fixtures/calibration [--seed 0]

CALIB is what scripts/calibration_set.py wrote (objects.toml, grasps.jsonl, hands/,
peer.jsonl), with the original code's numbers beside it: volumes.jsonl
(scripts/volume_reference.py) and rays.jsonl (scripts/ray_reference.py). Writes
OUT/objects.toml, OUT/objects/ (the meshes, as shipped), OUT/hands/, OUT/grasps.jsonl,
and OUT/peer.jsonl, OUT/volumes.jsonl, OUT/rays.jsonl: those files' lines for the kept
grasps, in order.
"""
import argparse
import json
import os
import random
import shutil
import tomllib


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("calib")
    ap.add_argument("out")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    with open(os.path.join(a.calib, "objects.toml"), "rb") as f:
        objects = tomllib.load(f)["object"]
    rng = random.Random(a.seed)
    drawn = [rng.choice([o for o in objects if o["id"].startswith(kind)])
             for kind in ("ycb/", "pybullet-random/")]
    ids = {o["id"] for o in drawn}
    os.makedirs(os.path.join(a.out, "objects"), exist_ok=True)
    os.makedirs(os.path.join(a.out, "hands"), exist_ok=True)
    with open(os.path.join(a.out, "objects.toml"), "w") as f:
        f.write(f'name = "calibration-seed{a.seed}-fixture"\n')
        for o in drawn:
            name = o["id"].replace("/", "_") + os.path.splitext(o["mesh"])[1]
            shutil.copyfile(o["mesh"], os.path.join(a.out, "objects", name))
            f.write(f'\n[[object]]\nid = {json.dumps(o["id"])}\n'
                    f'mesh = "objects/{name}"\nscale = {float(o.get("scale", 1.0))!r}\n')
    grasps = [json.loads(l) for l in open(os.path.join(a.calib, "grasps.jsonl")) if l.strip()]
    kept = [g for g in grasps if g["object"] in ids]
    with open(os.path.join(a.out, "grasps.jsonl"), "w") as f:
        for g in kept:
            shutil.copyfile(os.path.join(a.calib, g["hand"]["path"]),
                            os.path.join(a.out, g["hand"]["path"]))
            f.write(json.dumps(g) + "\n")
    for name in ["peer.jsonl", "volumes.jsonl", "rays.jsonl"]:
        lines = {r["id"]: r for r in map(json.loads, open(os.path.join(a.calib, name)))}
        with open(os.path.join(a.out, name), "w") as f:
            for g in kept:
                f.write(json.dumps(lines[g["id"]]) + "\n")
    print(f"{len(kept)} grasps on {sorted(ids)} in {a.out}")


if __name__ == "__main__":
    main()
