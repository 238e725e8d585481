#!/usr/bin/env python3
"""One-off conversion of an official SMPL model file (.pkl) to the .npz that
`smpl::BodyModel::load_npz` reads. Run it once on your machine; pgslam needs no Python after.

    pip install numpy scipy
    python3 models/convert_smpl_pkl.py SMPL_NEUTRAL.pkl SMPL_NEUTRAL.npz

Works for SMPL v1.0 (basicModel_*_lbs_10_207_0_v1.0.0.pkl, 10 shape components) and v1.1
(SMPL_{NEUTRAL,MALE,FEMALE}.pkl, 300 / 10 components), any gender. The official files pickle
chumpy arrays and a scipy sparse J_regressor; chumpy is not needed: its objects are unpickled
into a stand-in that keeps their data.

Output arrays: v_template [V,3], shapedirs [V,3,B], posedirs [V,3,207], J_regressor [24,V]
(dense), weights [V,24], kintree_table [2,24], f [F,3].
"""

import pickle
import sys

import numpy as np


class _ChumpyStandIn:
    """Receives the state of a pickled chumpy object; its array is under 'x'."""

    def __init__(self, *args, **kwargs):
        pass

    def __setstate__(self, state):
        self.__dict__.update(state if isinstance(state, dict) else {"x": state})


class _Unpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if module.startswith("chumpy"):
            return _ChumpyStandIn
        return super().find_class(module, name)


def as_array(v):
    if isinstance(v, _ChumpyStandIn):
        v = v.__dict__.get("x", v.__dict__.get("a"))
    if hasattr(v, "toarray"):  # scipy.sparse
        v = v.toarray()
    return np.asarray(v)


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    src, dst = sys.argv[1], sys.argv[2]
    with open(src, "rb") as f:
        data = _Unpickler(f, encoding="latin1").load()
    out = {k: as_array(data[k]) for k in ["v_template", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "f"]}
    out["f"] = out["f"].astype(np.int64)
    out["kintree_table"] = out["kintree_table"].astype(np.int64)
    v = out["v_template"].shape[0]
    assert out["shapedirs"].shape[:2] == (v, 3), out["shapedirs"].shape
    assert out["posedirs"].shape == (v, 3, 207), out["posedirs"].shape
    assert out["J_regressor"].shape == (24, v), out["J_regressor"].shape
    np.savez(dst, **{k: np.ascontiguousarray(a, dtype=a.dtype if a.dtype.kind == "i" else np.float64) for k, a in out.items()})
    print(f"wrote {dst}: V={v}, betas={out['shapedirs'].shape[2]}, faces={out['f'].shape[0]}")


if __name__ == "__main__":
    main()
