#!/usr/bin/env python3
"""Writes models/tiny/tiny_smpl_regressor.onnx, a stand-in with the SMPL-regressor contract of
`smpl::regressor` (no network weights), for testing the plumbing:

  input   crop          float32 [1, 3, 224, 224]  RGB in [0, 1]
  outputs body_pose     float32 [1, 23, 3]        axis-angle, here joint k = (0.01 k, 0, 0)
          global_orient float32 [1, 3]            here (mean of the red channel, 0, 0)
          betas         float32 [1, 10]           here 0.1 k
          camera        float32 [1, 3]            weak perspective (s, tx, ty), here (0.9, 0.05, -0.02)

    pip install onnx && python3 models/make_tiny_smpl_regressor_onnx.py
"""

import pathlib

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper


def main():
    inp = helper.make_tensor_value_info("crop", TensorProto.FLOAT, [1, 3, 224, 224])
    outs = [
        helper.make_tensor_value_info("body_pose", TensorProto.FLOAT, [1, 23, 3]),
        helper.make_tensor_value_info("global_orient", TensorProto.FLOAT, [1, 3]),
        helper.make_tensor_value_info("betas", TensorProto.FLOAT, [1, 10]),
        helper.make_tensor_value_info("camera", TensorProto.FLOAT, [1, 3]),
    ]
    pose = np.zeros((1, 23, 3), np.float32)
    pose[0, :, 0] = 0.01 * np.arange(23)
    init = [
        numpy_helper.from_array(pose, "pose_c"),
        numpy_helper.from_array((0.1 * np.arange(10, dtype=np.float32)).reshape(1, 10), "betas_c"),
        numpy_helper.from_array(np.array([[0.9, 0.05, -0.02]], np.float32), "camera_c"),
        numpy_helper.from_array(np.array([0], np.int64), "c0"),
        numpy_helper.from_array(np.array([1], np.int64), "c1"),
        numpy_helper.from_array(np.array([1.0, 0.0, 0.0], np.float32).reshape(1, 3), "x_axis"),
        numpy_helper.from_array(np.array([0.0], np.float32), "zero"),
    ]
    nodes = [
        # Keep the crop as an input the outputs depend on: global_orient.x = mean(red).
        helper.make_node("Slice", ["crop", "c0", "c1", "c1"], ["red"]),
        helper.make_node("ReduceMean", ["red"], ["red_mean"], keepdims=0),
        helper.make_node("Mul", ["x_axis", "red_mean"], ["global_orient"]),
        helper.make_node("Add", ["pose_c", "zero"], ["body_pose"]),
        helper.make_node("Add", ["betas_c", "zero"], ["betas"]),
        helper.make_node("Add", ["camera_c", "zero"], ["camera"]),
    ]
    graph = helper.make_graph(nodes, "tiny_smpl_regressor", [inp], outs, initializer=init)
    m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="pgslam")
    m.ir_version = 8
    onnx.checker.check_model(m)
    out = pathlib.Path(__file__).resolve().parent / "tiny" / "tiny_smpl_regressor.onnx"
    onnx.save(m, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
