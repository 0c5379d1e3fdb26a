"""Writes the fuzz targets' seed corpora (fuzz/corpus/TARGET/) from the project's
fixtures and from small files of each format made here; no MANO file is used (the
MANO-like pickle has MANO's keys and kinds of values, at a few vertices).

Run from the repository root with the parity peer's Python (numpy, scipy, trimesh):
    target/peer-venv/bin/python fuzz/make_corpus.py
"""

import io
import json
import pickle
import struct
import sys
import types
import zipfile
from collections import OrderedDict
from pathlib import Path

import numpy as np
import scipy.sparse

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "fuzz" / "corpus"


def put(target, name, data):
    d = OUT / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())


def grasps():
    lines = (ROOT / "tests/fixtures/parity/grasps.jsonl").read_text().splitlines()
    put("grasp_jsonl", "parity-3.jsonl", "\n".join(lines[:3]) + "\n")
    calib = (ROOT / "tests/fixtures/calibration/grasps.jsonl").read_text().splitlines()
    put("grasp_jsonl", "calibration-1.jsonl", calib[0] + "\r\n\r\n")
    rec = {"id": "g1", "object": "primitives/mug", "method": "m", "seed": 7,
           "hand": {"model": "open", "side": "left", "global_orient": [0.1, 0.2, 0.3],
                    "hand_pose": [0.0] * 45, "betas": [0.0] * 10,
                    "transl": [0.0, 0.05, 0.1], "flat_hand_mean": True},
           "object_pose": {"quat_wxyz": [1, 0, 0, 0], "translation": [0, 0, 0.1]},
           "score": 0.5, "meta": {"source": "x"}}
    rec2 = dict(rec, id="g2", object_pose={"rotation": {"axis_angle": [0, 1.5, 0]}})
    put("grasp_jsonl", "open-hand.jsonl", json.dumps(rec) + "\n\n" + json.dumps(rec2) + "\n")


def manifests():
    text = (ROOT / "tests/fixtures/parity/objects.toml").read_text()
    put("manifest_toml", "parity.toml", text)
    put("manifest_json", "parity.json", json.dumps(
        {"name": "parity", "objects": [
            {"id": "box", "mesh": "objects/box.obj", "category": "box", "scale": 1.0},
            {"id": "ycb/025_mug", "mesh": "mug.ply", "scale": 0.001}]}))


def meshes():
    put("mesh_obj", "box.obj", (ROOT / "tests/fixtures/parity/objects/box.obj").read_bytes())
    put("mesh_obj", "quads-negative.obj",
        "mtllib box.mtl\no quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\n"
        "f 1/1/1 2/1/1 3/1/1 4/1/1\ng second\nv 0 0 1\nf -1 -2 -3\n")
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    head = ("ply\nformat {fmt} 1.0\ncomment tetrahedron\nelement vertex 4\n"
            "property float x\nproperty float y\nproperty float z\nelement face 4\n"
            "property list uchar int vertex_indices\nend_header\n")
    ascii_body = "".join(f"{a} {b} {c}\n" for a, b, c in v) + "".join(
        f"3 {a} {b} {c}\n" for a, b, c in f)
    put("mesh_ply", "tetra-ascii.ply", head.format(fmt="ascii") + ascii_body)
    body = v.astype("<f4").tobytes() + b"".join(
        struct.pack("<B3i", 3, *map(int, t)) for t in f)
    put("mesh_ply", "tetra-binary.ply", head.format(fmt="binary_little_endian").encode() + body)
    quad = ("ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty double x\n"
            "property double y\nproperty double z\nelement face 1\n"
            "property list uchar uint vertex_index\nend_header\n").encode()
    quad += b"".join(struct.pack(">3d", *p) for p in [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    quad += struct.pack(">B4I", 4, 0, 1, 2, 3)
    put("mesh_ply", "quad-big-endian.ply", quad)
    tris = v[f]
    stl = "solid tetra\n" + "".join(
        "facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {a} {b} {c}\n" for a, b, c in t)
        + "endloop\nendfacet\n" for t in tris) + "endsolid tetra\n"
    put("mesh_stl", "tetra-ascii.stl", stl)
    binary = b"binary tetrahedron".ljust(80, b" ") + struct.pack("<I", len(tris))
    for t in tris:
        binary += struct.pack("<3f", 0, 0, 0) + t.astype("<f4").tobytes() + b"\0\0"
    put("mesh_stl", "tetra-binary.stl", binary)


def mano_like(n=5):
    """MANO's keys and kinds of values (float arrays, a sparse J_regressor, int faces,
    strings), at `n` vertices."""
    rng = np.random.default_rng(0)
    return {
        "v_template": rng.normal(size=(n, 3)),
        "f": np.array([[0, 1, 2], [1, 2, 3]], dtype=np.uint32),
        "weights": np.full((n, 16), 1 / 16),
        "kintree_table": np.array([[4294967295] + [0] * 15, list(range(16))], dtype=np.int64),
        "J_regressor": scipy.sparse.csc_matrix(np.eye(16, n)),
        "posedirs": rng.normal(size=(n, 3, 4)).astype(np.float32),
        "shapedirs": np.asfortranarray(rng.normal(size=(n, 3, 2))),
        "hands_components": rng.normal(size=(4, 45)),
        "hands_mean": np.zeros(45),
        "bs_style": "lbs",
        "bs_type": "lrotmin",
    }


def pickles():
    m = mano_like()
    for proto in (0, 2, 4, 5):
        put("pickle", f"mano-like-p{proto}.pkl", pickle.dumps(m, protocol=proto))
    put("mano_pkl", "mano-like-p2.pkl", pickle.dumps(m, protocol=2))
    put("mano_pkl", "mano-like-f4-p4.pkl", pickle.dumps(
        {k: (v.astype(np.float32) if isinstance(v, np.ndarray) and v.dtype == np.float64 else v)
         for k, v in m.items()}, protocol=4))
    meta = {"handPose": np.zeros(48, dtype=np.float32), "handTrans": np.array([0.0, 0.1, 0.5]),
            "handBeta": np.zeros(10), "objName": "025_mug", "objRot": np.zeros((3, 1)),
            "camMat": np.eye(3), "loss": np.float64(0.25), "flags": [True, None, 3, 2 ** 70],
            "pair": (1.5, b"raw"), "big": np.array([1, 2], dtype=">i8"), "set": {1, 2}}
    put("pickle", "ho3d-like-meta-p2.pkl", pickle.dumps(meta, protocol=2))
    put("pickle", "ho3d-like-meta-p4.pkl", pickle.dumps(meta, protocol=4))


def npy_bytes(a, allow_pickle=False):
    b = io.BytesIO()
    np.save(b, a, allow_pickle=allow_pickle)
    return b.getvalue()


def numpy_files():
    put("npy", "f8-2x3.npy", npy_bytes(np.arange(6.0).reshape(2, 3)))
    put("npy", "i4-fortran.npy", npy_bytes(np.asfortranarray(np.arange(6, dtype=np.int32).reshape(2, 3))))
    put("npy", "strings-U5.npy", npy_bytes(np.array(["mug", "apple"])))
    put("npy", "bytes-S4.npy", npy_bytes(np.array([b"ab", b"cdef"])))
    put("npy", "object-dict.npy", npy_bytes(np.array({"a": np.ones(2), "b": "x"}, dtype=object), True))
    put("npy", "bool-0d.npy", npy_bytes(np.array(True)))
    b = io.BytesIO()
    np.savez(b, verts=np.ones((3, 3), dtype=np.float32), name=np.array("mug"),
             seq=np.array({"body": {"params": np.zeros((2, 3))}}, dtype=object))
    put("npz", "savez-mixed.npz", b.getvalue())
    b = io.BytesIO()
    np.savez_compressed(b, a=np.arange(100, dtype=np.int16), b=np.eye(3))
    put("npz", "savez-compressed.npz", b.getvalue())
    put("npz", "grab-mug-lift.npz", (ROOT / "baselines/tests/fixtures/grab/s1/mug_lift.npz").read_bytes())


def checkpoint():
    """A torch zip checkpoint as `torch.save` lays it out (no torch needed): data.pkl
    rebuilds each tensor from a persistent storage id; storages are raw files."""
    torch = types.ModuleType("torch")
    utils = types.ModuleType("torch._utils")

    class FloatStorage:
        pass

    def _rebuild_tensor_v2(*args):
        raise NotImplementedError

    FloatStorage.__module__, FloatStorage.__qualname__ = "torch", "FloatStorage"
    _rebuild_tensor_v2.__module__ = "torch._utils"
    _rebuild_tensor_v2.__qualname__ = "_rebuild_tensor_v2"
    torch.FloatStorage = FloatStorage
    utils._rebuild_tensor_v2 = _rebuild_tensor_v2
    sys.modules["torch"], sys.modules["torch._utils"] = torch, utils

    class Storage:
        def __init__(self, key, values):
            self.key, self.values = key, values

    class Tensor:
        def __init__(self, storage, shape):
            self.storage, self.shape = storage, shape

        def __reduce__(self):
            stride = tuple(int(np.prod(self.shape[i + 1:])) for i in range(len(self.shape)))
            return (_rebuild_tensor_v2,
                    (self.storage, 0, tuple(self.shape), stride, False, OrderedDict()))

    class Pickler(pickle.Pickler):
        def persistent_id(self, obj):
            if isinstance(obj, Storage):
                return ("storage", FloatStorage, obj.key, "cpu", len(obj.values))
            return None

    storages = [Storage("0", np.arange(6, dtype="<f4")), Storage("1", np.ones(4, dtype="<f4"))]
    state = OrderedDict([("glide_model.w", Tensor(storages[0], (2, 3))),
                         ("ae.model.b", Tensor(storages[1], (4,)))])
    b = io.BytesIO()
    Pickler(b, protocol=2).dump({"epoch": 3, "state_dict": state})
    z = io.BytesIO()
    with zipfile.ZipFile(z, "w", zipfile.ZIP_STORED) as f:
        f.writestr("archive/data.pkl", b.getvalue())
        for s in storages:
            f.writestr(f"archive/data/{s.key}", s.values.tobytes())
        f.writestr("archive/version", "3\n")
    put("ckpt", "two-tensors.ckpt", z.getvalue())


def safetensors():
    tensors = [("a", "F32", [2, 2], np.arange(4, dtype="<f4").tobytes()),
               ("b", "I64", [3], np.arange(3, dtype="<i8").tobytes()),
               ("c", "F16", [1, 2], np.ones(2, dtype="<f2").tobytes())]
    header, data = {"__metadata__": {"format": "pt"}}, b""
    for name, dtype, shape, raw in tensors:
        header[name] = {"dtype": dtype, "shape": shape,
                        "data_offsets": [len(data), len(data) + len(raw)]}
        data += raw
    h = json.dumps(header).encode()
    h += b" " * (-len(h) % 8)
    put("safetensors", "three-tensors.safetensors", struct.pack("<Q", len(h)) + h + data)


def sweeps():
    put("sweep", "docs-example.toml", """out = "sweep-results"
protocols = ["strict"]
seeds = [0]

[[methods]]
name = "mine"
grasps = "grasps/mine.jsonl"

[[methods]]
name = "baseline"
grasps = "grasps/baseline.jsonl"

[[objects]]
name = "primitives"
source = "builtin:primitives"
protocols = ["strict", "grasptta"]
seeds = [0, 1]

[[objects]]
name = "ho3d"
source = "objects/ho3d.toml"

[eval]
no_sim = false
engine = "rapier"
hand_model = "open"
gravity_axis = "y"
mano_dir = "mano"
""")
    put("sweep", "minimal.toml",
        '[[methods]]\nname = "m"\ngrasps = "g.jsonl"\n\n[[objects]]\nname = "p"\n'
        'source = "builtin:primitives"\nprotocols = ["obman"]\n')


def prompts():
    for i, text in enumerate(["mug", "an image of a hand grasping a kettle", "Plate",
                              "Ein Würfel &amp; a cup&#33; &#x1F600; &nbsp;x",
                              "手 grasping ㈱ naïve   tabs\tand\nnewlines <|endoftext|>",
                              "it's they're we'll 123 4.5 !!!"]):
        put("tokenizer", f"prompt-{i}.txt", text)


for make in (grasps, manifests, meshes, pickles, numpy_files, checkpoint, safetensors,
             sweeps, prompts):
    make()
