#!/usr/bin/env python3
"""Cross-checks `cargo run --release -p smpl --example lbs` against an independent NumPy
implementation of SMPL's forward pass (Loper et al. 2015, as in the smplx package), on any
SMPL-format .npz, e.g. your converted SMPL_NEUTRAL.npz:

    python3 models/check_lbs_numpy.py MODEL.npz POSE.json

Prints the largest joint and vertex differences (metres).
"""

import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np


def rodrigues(v):
    t = np.linalg.norm(v)
    if t < 1e-12:
        return np.eye(3)
    k = v / t
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def lbs(m, pose):
    betas = np.zeros(m["shapedirs"].shape[2])
    b = np.asarray(pose.get("betas", []), dtype=float)
    betas[: len(b)] = b
    v_shaped = m["v_template"] + m["shapedirs"] @ betas
    J = m["J_regressor"] @ v_shaped
    thetas = np.vstack([pose.get("global_orient", [0, 0, 0]), np.asarray(pose["body_pose"], dtype=float).reshape(-1, 3)])
    R = np.stack([rodrigues(t) for t in thetas])
    feat = (R[1:] - np.eye(3)).reshape(-1)
    v_posed = v_shaped + m["posedirs"] @ feat
    parents = m["kintree_table"][0].astype(np.int64)
    G = np.zeros((len(J), 4, 4))
    for k in range(len(J)):
        local = np.eye(4)
        local[:3, :3] = R[k]
        local[:3, 3] = J[k] - (J[parents[k]] if k > 0 else 0)
        G[k] = local if k == 0 else G[parents[k]] @ local
    A = G.copy()
    A[:, :3, 3] -= np.einsum("kij,kj->ki", G[:, :3, :3], J)
    T = np.einsum("vk,kij->vij", m["weights"], A)
    v = np.einsum("vij,vj->vi", T[:, :3, :3], v_posed) + T[:, :3, 3]
    t = np.asarray(pose.get("transl", [0, 0, 0]), dtype=float)
    return G[:, :3, 3] + t, v + t


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    model, pose_path = sys.argv[1], sys.argv[2]
    m = dict(np.load(model))
    pose = json.loads(pathlib.Path(pose_path).read_text())
    joints, verts = lbs(m, pose)
    root = pathlib.Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as tmp:
        obj = pathlib.Path(tmp) / "out.obj"
        out = subprocess.run(["cargo", "run", "--quiet", "--release", "-p", "smpl", "--example", "lbs", "--", model, pose_path, str(obj)],
                             cwd=root, check=True, capture_output=True, text=True).stdout
        ours_j = np.asarray(json.loads(out)["joints"])
        ours_v = np.asarray([[float(x) for x in l.split()[1:]] for l in obj.read_text().splitlines() if l.startswith("v ")])
    print(f"max joint difference {np.abs(ours_j - joints).max():.3e} m, max vertex difference {np.abs(ours_v - verts).max():.3e} m")


if __name__ == "__main__":
    main()
