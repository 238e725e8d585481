#!/usr/bin/env python3
"""Writes the tiny ONNX models that test the flow crate's RAFT plumbing (no network weights).

    pip install onnx
    python3 models/make_tiny_flow_onnx.py   # -> models/tiny/tiny_flow.onnx, models/tiny/bad_flow.onnx

tiny_flow.onnx follows the RAFT contract of `crates/flow/src/raft.rs` (inputs `image1`,
`image2`: float32 [1,3,H,W] RGB 0-255; output `flow`: float32 [1,2,H,W]) and computes
u = (R1 - R2) / 255 + 1.5, v = -2, so a test can check input order, channel order, scale,
padding and cropping exactly. bad_flow.onnx names its output `out`, breaking the contract.
"""

import pathlib

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper


def model(output_name):
    dims = [1, 3, "H", "W"]
    inputs = [helper.make_tensor_value_info(n, TensorProto.FLOAT, dims) for n in ("image1", "image2")]
    output = helper.make_tensor_value_info(output_name, TensorProto.FLOAT, [1, 2, "H", "W"])
    consts = [
        numpy_helper.from_array(np.array([0], dtype=np.int64), "start"),
        numpy_helper.from_array(np.array([2], dtype=np.int64), "end"),
        numpy_helper.from_array(np.array([1], dtype=np.int64), "axis"),
        numpy_helper.from_array(np.array([1 / 255, 0], dtype=np.float32).reshape(1, 2, 1, 1), "scale"),
        numpy_helper.from_array(np.array([1.5, -2.0], dtype=np.float32).reshape(1, 2, 1, 1), "offset"),
    ]
    nodes = [
        helper.make_node("Sub", ["image1", "image2"], ["diff"]),
        helper.make_node("Slice", ["diff", "start", "end", "axis"], ["rg"]),
        helper.make_node("Mul", ["rg", "scale"], ["scaled"]),
        helper.make_node("Add", ["scaled", "offset"], [output_name]),
    ]
    graph = helper.make_graph(nodes, "tiny_flow", inputs, [output], initializer=consts)
    m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="pgslam")
    m.ir_version = 8
    onnx.checker.check_model(m)
    return m


def main():
    out = pathlib.Path(__file__).resolve().parent / "tiny"
    out.mkdir(exist_ok=True)
    onnx.save(model("flow"), out / "tiny_flow.onnx")
    onnx.save(model("out"), out / "bad_flow.onnx")
    print(f"wrote {out / 'tiny_flow.onnx'} and {out / 'bad_flow.onnx'}")


if __name__ == "__main__":
    main()
