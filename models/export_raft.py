#!/usr/bin/env python3
"""Exports torchvision's RAFT to the ONNX contract of pgslam's `flow::raft::OnnxFlow`.

Run on your own machine (it needs PyTorch, torchvision and, for trained weights, access to
download.pytorch.org):

    pip install torch torchvision onnx
    python3 models/export_raft.py --model large --height 480 --width 640 --out raft_large.onnx
    ORT_DYLIB_PATH=/abs/path/libonnxruntime.so.1.31.1 \\
        cargo run --release -p flow --features onnx --example flow -- A.png B.png out.flo --onnx raft_large.onnx

Contract (checked by `OnnxFlow::load`):
  inputs  image1, image2: float32 [1, 3, H, W], RGB in 0-255 (H, W multiples of 8)
  output  flow:           float32 [1, 2, H, W], (u, v) in pixels, image1 -> image2

torchvision's RAFT takes images in [-1, 1] and returns one flow per refinement iteration;
the wrapper below rescales the inputs and keeps the last (finest) prediction. `--height` and
`--width` set the traced size; the axes are exported as dynamic, but RAFT's correlation
volume makes memory grow with (H*W)^2, so export at the size you will run.
`--weights none` exports an untrained network (to test the plumbing without a download).
"""

import argparse

import torch
import torchvision.models.optical_flow as of


class ContractRaft(torch.nn.Module):
    def __init__(self, raft, iterations):
        super().__init__()
        self.raft = raft
        self.iterations = iterations

    def forward(self, image1, image2):
        flows = self.raft(image1 / 127.5 - 1.0, image2 / 127.5 - 1.0, num_flow_updates=self.iterations)
        return flows[-1]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", choices=["large", "small"], default="large")
    ap.add_argument("--weights", choices=["default", "none"], default="default")
    ap.add_argument("--iterations", type=int, default=12, help="refinement iterations (RAFT uses 12 at test time)")
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--opset", type=int, default=17)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    if args.height % 8 or args.width % 8:
        ap.error("height and width must be multiples of 8")

    build = of.raft_large if args.model == "large" else of.raft_small
    weights = None
    if args.weights == "default":
        weights = (of.Raft_Large_Weights if args.model == "large" else of.Raft_Small_Weights).DEFAULT
    net = ContractRaft(build(weights=weights, progress=True), args.iterations).eval()

    dummy = torch.rand(1, 3, args.height, args.width) * 255.0
    with torch.no_grad():
        torch.onnx.export(
            net,
            (dummy, dummy),
            args.out,
            input_names=["image1", "image2"],
            output_names=["flow"],
            dynamic_axes={"image1": {2: "H", 3: "W"}, "image2": {2: "H", 3: "W"}, "flow": {2: "H", 3: "W"}},
            opset_version=args.opset,
            dynamo=False,
        )
    print(f"wrote {args.out} (RAFT-{args.model}, weights {args.weights}, {args.iterations} iterations)")


if __name__ == "__main__":
    main()
