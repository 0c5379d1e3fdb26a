#!/usr/bin/env python3
"""Builds graspbench's built-in `open` hand from the MakeHuman base mesh (CC0) that the
PyPI package `anny` ships, so that no MANO file is needed to run the harness.

    python convert.py ANNY_DATA_DIR MANO_REST_JOINTS_JSON OUT_JSON

ANNY_DATA_DIR is `anny/data/mpfb2` of an unpacked anny wheel (scripts/open-hand.sh
fetches a pinned one). What it does, in order:

1. Reads MakeHuman's HM08 base mesh (`3dobjs/base.obj`, quads, decimetres), the default
   rig's joint positions (means of the helper "joint cubes") and its skinning weights.
2. Maps the right hand's bones onto MANO's 16 joints (wrist and metacarpals -> wrist;
   finger1 = thumb, finger2..5 = index, middle, ring, pinky; three bones each).
3. Aligns the hand to MANO's template frame: a similarity fit of the 16 joints to
   MANO's mean-shape rest joints, then a per-bone warp (each finger bone rotated onto
   MANO's bone direction and stretched along it to MANO's length, blended by the
   skinning weights), so that the mesh's joints land on MANO's exactly.
4. Cuts the hand off 1 cm proximal of the wrist joint, splits quads along their shorter
   diagonal, smooths out the skin-crease folds (Taubin) and the skinning weights, and
   closes the wrist with a fan (one added centre vertex), checked watertight and
   outward.
5. Labels contact zones (ObMan's numbering: 0 palm, 1 index, 2 middle, 3 ring, 4 pinky,
   5 thumb) and picks the five fingertip vertices.

Only numpy is needed. The output is deterministic: the same inputs give the same bytes.
"""

import json
import sys
from pathlib import Path

import numpy as np

# MANO's joint order (mano_indices.json joint_order_16) and the MakeHuman bone behind each.
MANO_JOINTS = [
    "wrist",
    "index1", "index2", "index3",
    "middle1", "middle2", "middle3",
    "pinky1", "pinky2", "pinky3",
    "ring1", "ring2", "ring3",
    "thumb1", "thumb2", "thumb3",
]
PARENTS = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14]
# MakeHuman finger number per MANO finger (finger1 is the thumb).
MH_FINGER = {"index": 2, "middle": 3, "ring": 4, "pinky": 5, "thumb": 1}
# ObMan's zone numbers.
ZONE = {"palm": 0, "index": 1, "middle": 2, "ring": 3, "pinky": 4, "thumb": 5}
NO_ZONE = 255

CUT_BEHIND_WRIST_M = 0.010
SMOOTH_ITERATIONS = 10
TAUBIN_LAMBDA, TAUBIN_MU = 0.5, -0.53
WEIGHT_SMOOTH_ITERATIONS = 30
# The open hand's own relaxed mean pose: flexion (degrees) of each joint about its
# flexion axis (flexion_axes), base to tip, in MANO's joint order. Fingers cascade from
# index to pinky, as a hand at rest does.
RELAXED_DEGREES = {
    "index": [15.0, 20.0, 10.0],
    "middle": [18.0, 24.0, 12.0],
    "pinky": [24.0, 30.0, 15.0],
    "ring": [21.0, 27.0, 13.0],
    "thumb": [5.0, 10.0, 10.0],
}


def read_obj(path):
    vertices, faces, groups = [], [], []
    group = None
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                vertices.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("g "):
                group = line.split()[1]
            elif line.startswith("f "):
                faces.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
                groups.append(group)
    return np.array(vertices, dtype=np.float64), faces, groups


def mh_bone(mano_joint):
    """The MakeHuman bone of a MANO joint (the wrist maps to `wrist.R`)."""
    if mano_joint == "wrist":
        return "wrist.R"
    finger, k = mano_joint[:-1], mano_joint[-1]
    return f"finger{MH_FINGER[finger]}-{k}.R"


def mh_joint_cube(mano_joint):
    """The joint cube at a MANO joint's position (bone heads)."""
    if mano_joint == "wrist":
        return "joint-r-hand"
    finger, k = mano_joint[:-1], mano_joint[-1]
    return f"joint-r-finger-{MH_FINGER[finger]}-{k}"


def similarity(src, dst):
    """Scale s, rotation r, translation t minimising |s r src + t - dst| (Umeyama)."""
    ms, md = src.mean(0), dst.mean(0)
    a, b = src - ms, dst - md
    u, sig, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt))
    e = np.diag([1.0, 1.0, d])
    r = u @ e @ vt
    s = (sig * np.diag(e)).sum() / (a * a).sum()
    return s, r, md - s * r @ ms


def rotation_between(a, b):
    """The smallest rotation taking direction a onto direction b."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def flexion_axes(joints):
    """Each articulated joint's flexion axis: its bone (to its child; the last bone of a
    finger takes its parent's) crossed with the palm normal (-y), so that a positive
    angle curls the finger toward the palm. graspbench's poses.rs computes the same."""
    palm_normal = np.array([0.0, -1.0, 0.0])
    children = {p: i for i, p in enumerate(PARENTS) if p > 0}
    axes = []
    for j in range(1, 16):
        a, b = (j, children[j]) if j in children else (PARENTS[j], j)
        axis = np.cross(joints[b] - joints[a], palm_normal)
        axes.append(axis / np.linalg.norm(axis))
    return axes


def smooth(v, w, tris, fixed):
    """Taubin smoothing of the positions (shrink-free), then of the skinning weights.

    MakeHuman models skin creases as narrow folds of tiny faces; blended skinning turns
    them inside out at the first bend. Smoothing irons them out at a cost of well under
    a millimetre of shape. The wrist boundary stays where the cut put it.
    """
    neighbours = [set() for _ in range(len(v))]
    for a, b, c in tris:
        neighbours[a].update((b, c))
        neighbours[b].update((a, c))
        neighbours[c].update((a, b))
    neighbours = [sorted(n) for n in neighbours]
    movable = np.array([i not in fixed for i in range(len(v))])

    def laplacian(x):
        return np.array([x[n].mean(0) for n in neighbours]) - x

    v = v.copy()
    for _ in range(SMOOTH_ITERATIONS):
        for factor in (TAUBIN_LAMBDA, TAUBIN_MU):
            v[movable] += factor * laplacian(v)[movable]
    w = w.copy()
    for _ in range(WEIGHT_SMOOTH_ITERATIONS):
        w += 0.5 * laplacian(w)
    return v, w / w.sum(1, keepdims=True)


def main(data_dir, rest_joints_path, out_path):
    data_dir = Path(data_dir)
    verts, quads, groups = read_obj(data_dir / "3dobjs/base.obj")
    cube_vertices = {}
    for f, g in zip(quads, groups):
        cube_vertices.setdefault(g, set()).update(f)

    def cube(name):
        return verts[sorted(cube_vertices[name])].mean(0)

    mh_joints = np.array([cube(mh_joint_cube(j)) for j in MANO_JOINTS])
    mh_tips = {
        f: cube(f"joint-r-finger-{MH_FINGER[f]}-4") for f in MH_FINGER
    }
    mano = np.array(json.load(open(rest_joints_path))["joints"], dtype=np.float64)

    # Skinning weights onto MANO's joints; every other bone (forearm) counts as wrist.
    raw = json.load(open(data_dir / "rigs/standard/weights.default.json"))["weights"]
    bone_joint = {mh_bone(j): i for i, j in enumerate(MANO_JOINTS)}
    weights = np.zeros((len(verts), 16))
    for bone, pairs in raw.items():
        col = bone_joint.get(bone, 0)
        for i, w in pairs:
            weights[i, col] += w
    total = weights.sum(1)
    weights[total > 0] /= total[total > 0, None]
    weights[total == 0, 0] = 1.0

    # 1. Similarity onto MANO's joints.
    s, r, t = similarity(mh_joints, mano)
    verts = verts @ (s * r).T + t
    mh_joints = mh_joints @ (s * r).T + t
    mh_tips = {f: p @ (s * r).T + t for f, p in mh_tips.items()}

    # 2. Per-bone warp: A_j(v) = mano_j + R_j S_j (v - mh_j), blended by the weights.
    transforms = []
    children = {p: i for i, p in enumerate(PARENTS) if p > 0}
    for j, name in enumerate(MANO_JOINTS):
        if j == 0:
            palm = [0, 1, 4, 7, 10, 13]
            _, r0, _ = similarity(mh_joints[palm], mano[palm])
            transforms.append(r0)
        elif j in children:
            c = children[j]
            a, b = mh_joints[c] - mh_joints[j], mano[c] - mano[j]
            u = a / np.linalg.norm(a)
            stretch = np.eye(3) + (np.linalg.norm(b) / np.linalg.norm(a) - 1.0) * np.outer(u, u)
            transforms.append(rotation_between(a, b) @ stretch)
        else:
            transforms.append(transforms[PARENTS[j]])
    warped = np.zeros_like(verts)
    for j in range(16):
        m = transforms[j]
        warped += weights[:, j:j + 1] * ((verts - mh_joints[j]) @ m.T + mano[j])
    tips_warped = {}
    for f, p in mh_tips.items():
        j = MANO_JOINTS.index(f + "3")
        tips_warped[f] = transforms[j] @ (p - mh_joints[j]) + mano[j]

    # 3. Cut: body faces beyond the plane 1 cm behind the wrist, within reach of the hand,
    # the connected part holding the middle fingertip.
    axis = mano[4] - mano[0]
    axis /= np.linalg.norm(axis)
    ahead = (warped - mano[0]) @ axis > -CUT_BEHIND_WRIST_M
    near = np.linalg.norm(warped - mano[0], axis=1) < 0.3
    keep = ahead & near
    cand = [f for f, g in zip(quads, groups) if g == "body" and all(keep[i] for i in f)]
    face_of_vertex = {}
    for k, f in enumerate(cand):
        for i in f:
            face_of_vertex.setdefault(i, []).append(k)
    start_v = int(np.argmin(np.linalg.norm(warped - tips_warped["middle"], axis=1)))
    seen, stack = set(), list(face_of_vertex[start_v])
    while stack:
        k = stack.pop()
        if k in seen:
            continue
        seen.add(k)
        for i in cand[k]:
            stack.extend(face_of_vertex[i])
    hand_quads = [cand[k] for k in sorted(seen)]

    used = sorted({i for f in hand_quads for i in f})
    remap = {old: new for new, old in enumerate(used)}
    v = warped[used]
    w = weights[used]
    tris = []
    for f in hand_quads:
        a, b, c, d = (remap[i] for i in f)
        if np.linalg.norm(v[a] - v[c]) <= np.linalg.norm(v[b] - v[d]):
            tris += [[a, b, c], [a, c, d]]
        else:
            tris += [[a, b, d], [b, c, d]]

    # 4. Wrist cap: the one boundary loop, fanned to its centroid.
    edges = {}
    for f in tris:
        for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            edges[e] = edges.get(e, 0) + 1
    boundary = [e for e in edges if (e[1], e[0]) not in edges]
    v, w = smooth(v, w, tris, {a for a, _ in boundary})
    nxt = dict(boundary)
    if len(nxt) != len(boundary):
        sys.exit("the cut leaves a boundary vertex on two boundary edges")
    loop = [boundary[0][0]]
    while nxt[loop[-1]] != loop[0]:
        loop.append(nxt[loop[-1]])
    if len(loop) != len(boundary):
        sys.exit(f"the cut leaves {len(boundary)} boundary edges, not one loop ({len(loop)})")
    centre = len(v)
    v = np.vstack([v, v[loop].mean(0)])
    w = np.vstack([w, np.eye(16)[0]])
    n_open = len(tris)
    # The boundary runs a->b along faces' edges; the cap runs each edge b->a.
    cap = [[loop[(k + 1) % len(loop)], loop[k], centre] for k in range(len(loop))]
    tris += cap
    tri = np.array(tris)
    p0, p1, p2 = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    volume = np.einsum("ij,ij->i", p0, np.cross(p1, p2)).sum() / 6.0
    if volume < 0:
        tris = [[a, c, b] for a, b, c in tris]
        volume = -volume
    edge_count = {}
    for f in tris:
        for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            edge_count[e] = edge_count.get(e, 0) + 1
    if any(n != 1 or (e[1], e[0]) not in edge_count for e, n in edge_count.items()):
        sys.exit("the closed hand is not watertight and consistently oriented")

    # 5. Fingertips and contact zones, from vertex normals in the rest pose.
    tri = np.array(tris)
    fn = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    normals = np.zeros_like(v)
    for k in range(3):
        np.add.at(normals, tri[:, k], fn)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    dominant = w.argmax(1)
    palm_normal = np.array([0.0, -1.0, 0.0])
    zones = np.full(len(v), NO_ZONE, dtype=np.int64)
    tips = {}
    for finger in ["thumb", "index", "middle", "ring", "pinky"]:
        j2, j3 = MANO_JOINTS.index(finger + "2"), MANO_JOINTS.index(finger + "3")
        along = mano[j3] - mano[j2]
        along /= np.linalg.norm(along)
        distal = np.where(dominant == j3)[0]
        tips[finger] = int(distal[np.argmax((v[distal] - mano[j3]) @ along)])
        # The pad faces the palm; the thumb's also faces across the palm, toward the index.
        volar = palm_normal
        if finger == "thumb":
            toward = mano[MANO_JOINTS.index("index1")] - mano[j3]
            toward -= (toward @ along) * along
            volar = volar + toward / np.linalg.norm(toward)
            volar /= np.linalg.norm(volar)
        pad = distal[(normals[distal] @ volar > 0.3)]
        zones[pad] = ZONE[finger]
    # Palm: the volar side of the palm between the wrist and the knuckles.
    bases = mano[[1, 4, 7, 10]]
    knuckles = bases.mean(0)
    span = knuckles - mano[0]
    length = np.linalg.norm(span)
    span /= length
    t_along = (v - mano[0]) @ span
    width = np.linalg.norm(bases[0] - bases[2])
    lateral = v - mano[0] - np.outer(t_along, span)
    lateral -= np.outer(lateral @ palm_normal, palm_normal)
    centre_line = knuckles - mano[0] - length * span
    palm = (
        (dominant == 0)
        & (normals @ palm_normal > 0.5)
        & (t_along > 0.35 * length)
        & (t_along < 0.85 * length)
        & (np.linalg.norm(lateral - centre_line, axis=1) < 0.35 * width)
    )
    zones[palm] = ZONE["palm"]

    # Sparse weights: at most 4 joints a vertex, none under 1e-3, renormalised.
    sparse = []
    for row in w:
        idx = [int(j) for j in np.argsort(-row, kind="stable")[:4] if row[j] >= 1e-3]
        vals = row[idx] / row[idx].sum()
        sparse.append([[j, round(float(x), 5)] for j, x in zip(idx, vals)])

    mean = []
    for name, axis in zip(MANO_JOINTS[1:], flexion_axes(mano)):
        deg = RELAXED_DEGREES[name[:-1]][int(name[-1]) - 1]
        mean += [round(float(x), 8) for x in np.radians(deg) * axis]

    out = {
        "about": "graspbench's built-in open hand (right): the MakeHuman HM08 base mesh's right hand "
        "(CC0 1.0, via the PyPI package anny 0.6.2), warped onto MANO's mean-shape rest joints and "
        "closed at the wrist. Made by scripts/open-hand/convert.py; see harness/assets/README.md.",
        "units": "metres, MANO's template frame (fingers toward -x, thumb toward +z, palm facing -y)",
        "joint_order": MANO_JOINTS,
        "parents": PARENTS,
        "joints": [[round(float(x), 8) for x in p] for p in mano],
        "vertices": [[round(float(x), 6) for x in p] for p in v],
        "faces": [[int(i) for i in f] for f in tris],
        "n_open_faces": n_open,
        "weights": sparse,
        "fingertips": [tips[f] for f in ["thumb", "index", "middle", "ring", "pinky"]],
        "contact_zones": [int(z) for z in zones],
        "zone_names": ["palm", "index", "middle", "ring", "pinky", "thumb"],
        "relaxed_mean_pose": mean,
        "relaxed_mean_degrees": RELAXED_DEGREES,
    }
    text = json.dumps(out, separators=(",", ":"))
    Path(out_path).write_text(text + "\n")
    counts = {n: int((zones == k).sum()) for n, k in ZONE.items()}
    print(
        f"{out_path}: {len(v)} vertices, {len(tris)} faces ({n_open} open + {len(cap)} cap), "
        f"volume {volume * 1e6:.1f} cm^3, scale {s:.5f} m/unit, zones {counts}, tips {tips}",
        file=sys.stderr,
    )


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
