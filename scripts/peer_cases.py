#!/usr/bin/env python3
"""Turn a graspbench grasp file (mesh hands) and its object manifest into the peer's
cases.json (shared/peer/reference_metrics.py): objects posed into the hand frame,
written as OBJ into OUT. Also writes OUT/grasps-xR.jsonl, the grasp file repeated R
times with distinct ids and absolute hand paths, for timing graspbench on many grasps.

    python peer_cases.py MANIFEST.toml GRASPS.jsonl OUT [R]
"""
import json
import os
import sys
import tomllib

import numpy as np
import trimesh


def main():
    manifest, grasps, out = sys.argv[1:4]
    repeat = int(sys.argv[4]) if len(sys.argv) > 4 else 20
    os.makedirs(out, exist_ok=True)
    with open(manifest, "rb") as f:
        m = tomllib.load(f)
    base = os.path.dirname(os.path.abspath(manifest))
    meshes = {o["id"]: os.path.join(base, o["mesh"]) for o in m["object"]}
    scales = {o["id"]: float(o.get("scale", 1.0)) for o in m["object"]}
    gdir = os.path.dirname(os.path.abspath(grasps))
    records = [json.loads(l) for l in open(grasps) if l.strip()]
    cases = []
    for i, r in enumerate(records):
        obj = trimesh.load(meshes[r["object"]], process=False, force="mesh")
        pose = r.get("object_pose", {})
        rot = np.array(pose.get("rotation", np.eye(3)), dtype=float)
        t = np.array(pose.get("translation", [0, 0, 0]), dtype=float)
        posed = trimesh.Trimesh((obj.vertices * scales[r["object"]]) @ rot.T + t, obj.faces,
                                process=False)
        path = os.path.join(out, f"object_{i:03d}.obj")
        posed.export(path, digits=12)
        r["hand"]["path"] = os.path.join(gdir, r["hand"]["path"])
        cases.append({"id": r["id"], "hand_mesh": r["hand"]["path"], "object_mesh": path, "hand_faces": "as_is"})
    with open(os.path.join(out, "cases.json"), "w") as f:
        json.dump(cases, f)
    with open(os.path.join(out, f"grasps-x{repeat}.jsonl"), "w") as f:
        for k in range(repeat):
            for r in records:
                f.write(json.dumps(dict(r, id=f"{r['id']}#{k}")) + "\n")


if __name__ == "__main__":
    main()
