#!/usr/bin/env python3
"""Frees the input size of the converted CenterNet (`centernet.onnx`, as convert.py writes it
with its input fixed to [1, 512, 512, 3]), so that perception can feed a smaller input.

    V/bin/python models/human-models/free_input_size.py [--dir models/human-models]

Needs only onnx and onnxruntime (no TensorFlow). The network is convolutional; only its
box decoding bakes in the 512 × 512 input, in two constants tf2onnx folded:
1. the box-size map is flattened to [16384, 4] (128 × 128 cells): made [-1, 4];
2. a cell index is split into row and column by the map's width, 128: that width is now
   computed from the input (its width / 4, the head's stride).
The input's height and width become the symbols `height` and `width` (multiples of 32, the
backbone's stride). The result is checked against the fixed model at 512 × 512 on seeded
inputs, and SHA256SUMS and provenance.json are updated.
"""

import argparse
import hashlib
import json
import os
import pathlib
import sys

import numpy as np
import onnx
import onnxruntime as ort
from onnx import helper
from onnx import numpy_helper as nh

HERE = os.path.dirname(os.path.abspath(__file__))
MODEL = "centernet.onnx"
FLAT_BOXES = "const_fold_opt__843"
MAP_WIDTH = "tower_0/strided_slice_6:0"
STRIDE = 4
TOLERANCE = 1e-3


def freed(model):
    """The model with its input size free; exits if it is not the graph convert.py makes."""
    inits = {i.name: i for i in model.graph.initializer}
    if FLAT_BOXES not in inits or MAP_WIDTH not in inits:
        sys.exit(f"{MODEL}: constants {FLAT_BOXES}, {MAP_WIDTH} not found (already freed?)")
    flat, width = nh.to_array(inits[FLAT_BOXES]), nh.to_array(inits[MAP_WIDTH])
    if flat.tolist() != [16384, 4] or width.tolist() != 128:
        sys.exit(f"{MODEL}: unexpected constants {flat.tolist()}, {width.tolist()}")
    inits[FLAT_BOXES].CopyFrom(nh.from_array(np.array([-1, 4], flat.dtype), FLAT_BOXES))
    model.graph.initializer.remove(inits[MAP_WIDTH])
    model.graph.initializer.extend(
        [
            nh.from_array(np.array(2, np.int64), "free_size/width_axis"),
            nh.from_array(np.array(STRIDE, np.int64), "free_size/stride"),
        ]
    )
    nodes = [
        helper.make_node("Shape", ["image"], ["free_size/shape"]),
        helper.make_node("Gather", ["free_size/shape", "free_size/width_axis"], ["free_size/width"], axis=0),
        helper.make_node("Div", ["free_size/width", "free_size/stride"], ["free_size/map_width"]),
        helper.make_node(
            "Cast", ["free_size/map_width"], [MAP_WIDTH], to=helper.np_dtype_to_tensor_dtype(width.dtype)
        ),
    ]
    for n in reversed(nodes):
        model.graph.node.insert(0, n)
    dims = model.graph.input[0].type.tensor_type.shape.dim
    for d, name in ((dims[1], "height"), (dims[2], "width")):
        d.Clear()
        d.dim_param = name
    # Shapes inferred for the fixed input would contradict the free one.
    del model.graph.value_info[:]
    onnx.checker.check_model(model)
    return model


def seeded_inputs():
    """Noise, and a dark person-sized figure on grey, at 512 × 512."""
    rng = np.random.default_rng(7)
    noise = rng.uniform(0, 255, (1, 512, 512, 3)).astype(np.float32)
    figure = np.full((1, 512, 512, 3), 200, np.float32)
    figure[:, 80:450, 220:300] = 40
    figure[:, 40:120, 235:285] = 90
    return {"noise": noise, "figure": figure}


def difference(got, want):
    """Max |free − fixed| over the boxes scoring ≥ 0.2, or over the scores where none does:
    boxes of nearly equal low scores swap places in the top-100 list (as in convert.py)."""
    keep = want[0, :, 4] >= 0.2
    if not keep.any():
        return float(np.abs(got[0, :, 4] - want[0, :, 4]).max())
    return float(np.abs(got[0][keep] - want[0][keep]).max())


def sha256(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", default=HERE, help="the folder holding centernet.onnx")
    args = ap.parse_args()
    path = pathlib.Path(args.dir, MODEL)
    fixed = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    model = freed(onnx.load(str(path)))
    free = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    diffs = {}
    for name, x in seeded_inputs().items():
        want = fixed.run(["detections"], {"image": x})[0]
        got = free.run(["detections"], {"image": x})[0]
        diffs[name] = difference(got, want)
    print("max |free - fixed| at 512 x 512:", diffs)
    if max(diffs.values()) > TOLERANCE:
        sys.exit(f"difference above {TOLERANCE}")
    onnx.save(model, str(path))

    sums_path = pathlib.Path(args.dir, "SHA256SUMS")
    sums = dict(reversed(line.split()) for line in sums_path.read_text().splitlines())
    sums[MODEL] = sha256(path)
    sums_path.write_text("".join(f"{d}  {n}\n" for n, d in sorted(sums.items())))
    prov_path = pathlib.Path(args.dir, "provenance.json")
    provenance = json.loads(prov_path.read_text())
    entry = provenance["models"][MODEL]
    entry["input"]["shape"] = [1, "height", "width", 3]
    entry["input_size_freed"] = {
        "by": "free_input_size.py",
        "onnx": onnx.__version__,
        "onnxruntime": ort.__version__,
        "max_abs_difference_vs_fixed_at_512": diffs,
    }
    prov_path.write_text(json.dumps(provenance, indent=2) + "\n")
    print("wrote", path, sums[MODEL])


if __name__ == "__main__":
    main()
