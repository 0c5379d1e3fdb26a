#!/usr/bin/env python3
"""pybullet's own convex decomposition of every case's object, for
`harness/examples/legacy_drop_calibration.rs` (`PYBULLET_HULLS=OUT`): the object centred
on its vertex mean and given to `p.vhacd` with the arguments the peer (and GraspTTA's
`run_simulation`) pass, the hulls read back and moved to the case's frame.

    target/peer-venv/bin/python scripts/pybullet_hulls.py CASES.json OUT

Writes OUT/<object file stem>.json: {"id": ..., "hulls": [[[x, y, z], ...], ...]}.
Cases already written are skipped, so an interrupted run picks up where it stopped.
About 0.7 s a case on one core.
"""
import json
import os
import sys
import tempfile

import pybullet as p
import trimesh


def hulls_of(path, tmp):
    """pybullet's V-HACD hulls of the mesh at `path`, in its own frame."""
    obj = trimesh.load(path, process=False, force="mesh")
    com = obj.vertices.mean(0)
    src, dst = os.path.join(tmp, "o.obj"), os.path.join(tmp, "d.obj")
    trimesh.Trimesh(obj.vertices - com, obj.faces, process=False).export(src)
    # V-HACD prints its progress on file descriptor 1; keep this script's stdout clean.
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        p.vhacd(src, dst, os.path.join(tmp, "log.txt"), concavity=0.001, alpha=0.05,
                beta=0.0, minVolumePerCH=0.0001, resolution=1000, maxNumVerticesPerCH=64,
                planeDownsampling=4, convexhullDownsampling=4, pca=0, mode=0)
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    hulls = []
    for line in open(dst):
        if line.startswith("o "):
            hulls.append([])
        elif line.startswith("v "):
            if not hulls:
                hulls.append([])
            v = [float(x) for x in line.split()[1:4]]
            hulls[-1].append([v[i] + com[i] for i in range(3)])
    return hulls


def main():
    cases_path, out = sys.argv[1:3]
    cases = json.load(open(cases_path))
    base = os.path.dirname(os.path.abspath(cases_path))
    os.makedirs(out, exist_ok=True)
    p.connect(p.DIRECT)
    with tempfile.TemporaryDirectory() as tmp:
        for i, c in enumerate(cases):
            path = os.path.join(base, c["object_mesh"])
            stem = os.path.splitext(os.path.basename(path))[0]
            dest = os.path.join(out, f"{stem}.json")
            if os.path.exists(dest):
                continue
            record = {"id": c["id"], "hulls": hulls_of(path, tmp)}
            part = dest + ".part"
            with open(part, "w") as f:
                json.dump(record, f)
            os.replace(part, dest)
            print(f"{i + 1}/{len(cases)} {c['id']}: {len(record['hulls'])} hulls",
                  file=sys.stderr)


if __name__ == "__main__":
    main()
