#!/usr/bin/env python3
"""Reproducible conversion of MediaPipe's selfie segmentation and BlazePose landmark models
(Apache-2.0) from the TFLite files in the PyPI `mediapipe==0.10.14` wheel to the ONNX files
`perception` loads, verified against TFLite.

    python3 models/mediapipe/convert.py [--wheel mediapipe-0.10.14-...whl] [--out models/mediapipe]

Needs the pinned packages of `requirements.txt` (tensorflow-cpu for the TFLite reference,
tf2onnx, onnx, onnxruntime). Without `--wheel` the wheel is fetched with
`pip download --no-deps mediapipe==0.10.14`. Steps per model: tf2onnx (opset 17); for the
selfie model, MediaPipe's custom op `Convolution2DTransposeBias` (which ONNX Runtime lacks) is
replaced by a standard ConvTranspose between NHWC↔NCHW transposes; constants that are exactly
float16 (the TFLite files store their weights so) are kept as float16 behind a Cast; tensors
are renamed to the contract in `README.md`; outputs are compared with TFLite's on seeded inputs and the run fails
beyond the tolerances below. `SHA256SUMS` and `provenance.json` are rewritten.
"""

import argparse
import hashlib
import json
import pathlib
import subprocess
import sys
import tempfile
import zipfile

import numpy as np
import onnx
import onnxruntime as ort
import tensorflow as tf
import tf2onnx
from onnx import helper, numpy_helper

WHEEL = "mediapipe==0.10.14"
SELFIE = "mediapipe/modules/selfie_segmentation/selfie_segmentation.tflite"
POSE = "mediapipe/modules/pose_landmark/pose_landmark_full.tflite"
# ONNX tensor names of the contract (tf2onnx name -> contract name).
SELFIE_NAMES = {"input_1": "image", "activation_10": "person"}
POSE_NAMES = {
    "input_1": "image",
    "Identity": "landmarks",
    "Identity_1": "presence",
    "Identity_2": "segmentation",
    "Identity_3": "heatmaps",
    "Identity_4": "world_landmarks",
}
# Largest |ONNX − TFLite| allowed per output (units: probability, pixels of the 256² crop,
# logits, metres). TFLite runs both models through its XNNPACK delegate (the only resolver
# with the custom op), whose kernels round differently: the selfie model agrees to ~1e-9 on
# noise but to ~7e-4 at a few pixels of the sharp-edged blob image.
TOLERANCE = {
    "person": 1e-3,
    "landmarks": 1e-2,
    "presence": 1e-5,
    # compared as probabilities (sigmoid of the logits): far-saturated logits differ more
    "segmentation": 1e-2,
    "heatmaps": 1e-3,
    "world_landmarks": 1e-4,
}


def extract(wheel: pathlib.Path, member: str, out: pathlib.Path) -> pathlib.Path:
    with zipfile.ZipFile(wheel) as z:
        path = out / pathlib.Path(member).name
        path.write_bytes(z.read(member))
    return path


def convert(tflite: pathlib.Path) -> onnx.ModelProto:
    model, _ = tf2onnx.convert.from_tflite(str(tflite), opset=17)
    return model


def replace_transpose_conv_bias(model: onnx.ModelProto) -> int:
    """Replaces each `Convolution2DTransposeBias` (NHWC in and out, OHWI weights, bias) by
    Transpose → ConvTranspose → Transpose. Returns how many were replaced."""
    g = model.graph
    inits = {t.name: t for t in g.initializer}
    replaced = 0
    for i, node in enumerate(list(g.node)):
        if not node.op_type.endswith("Convolution2DTransposeBias"):
            continue
        x, w_name, b_name = node.input
        w = numpy_helper.to_array(inits[w_name])  # O, H, W, I
        if w.shape[1:3] != (2, 2):
            sys.exit(f"unexpected transpose-conv kernel {w.shape}")
        w_onnx = np.ascontiguousarray(w.transpose(3, 0, 1, 2))  # I, O, H, W
        w_new = f"{w_name}_ConvTranspose_IOHW"
        g.initializer.append(numpy_helper.from_array(w_onnx, w_new))
        nchw, y = f"{node.name}_nchw_in", f"{node.name}_nchw_out"
        new = [
            helper.make_node("Transpose", [x], [nchw], perm=[0, 3, 1, 2]),
            helper.make_node(
                "ConvTranspose",
                [nchw, w_new, b_name],
                [y],
                kernel_shape=[2, 2],
                strides=[2, 2],
            ),
            helper.make_node("Transpose", [y], list(node.output), perm=[0, 2, 3, 1]),
        ]
        g.node.remove(node)
        for k, n in enumerate(new):
            g.node.insert(i + k, n)
        replaced += 1
    # The custom domain is no longer used.
    kept = [o for o in model.opset_import if o.domain in ("", "ai.onnx")]
    del model.opset_import[:]
    model.opset_import.extend(kept)
    return replaced


def store_half(model: onnx.ModelProto) -> int:
    """Stores each large float32 constant that is exactly a float16 (the TFLite files keep
    their weights in float16, which tf2onnx widens) as float16 plus a Cast back, halving the
    file without changing a single value. Returns how many were narrowed."""
    g = model.graph
    narrowed = 0
    for t in list(g.initializer):
        if t.data_type != onnx.TensorProto.FLOAT:
            continue
        a = numpy_helper.to_array(t)
        if a.size < 1024 or not np.array_equal(a.astype(np.float16).astype(np.float32), a):
            continue
        half = numpy_helper.from_array(a.astype(np.float16), f"{t.name}_f16")
        g.initializer.remove(t)
        g.initializer.append(half)
        g.node.insert(0, helper.make_node("Cast", [half.name], [t.name], to=onnx.TensorProto.FLOAT))
        narrowed += 1
    return narrowed


def rename(model: onnx.ModelProto, names: dict) -> None:
    for n in model.graph.node:
        n.input[:] = [names.get(x, x) for x in n.input]
        n.output[:] = [names.get(x, x) for x in n.output]
    for v in list(model.graph.input) + list(model.graph.output):
        v.name = names.get(v.name, v.name)


def test_inputs() -> list:
    """Seeded inputs in [0, 1]: uniform noise, a smooth colour ramp, a grey frame with a dark
    upright blob (person-like), all 1×256×256×3 NHWC."""
    rng = np.random.default_rng(7)
    yy, xx = np.mgrid[0:256, 0:256].astype(np.float32) / 255.0
    ramp = np.stack([xx, yy, 1.0 - xx * yy], axis=-1)
    blob = np.full((256, 256, 3), 0.7, np.float32)
    inside = ((xx - 0.5) / 0.18) ** 2 + ((yy - 0.55) / 0.4) ** 2 < 1.0
    blob[inside] = [0.25, 0.2, 0.3]
    return [rng.random((1, 256, 256, 3), dtype=np.float32), ramp[None], blob[None]]


def verify(tflite: pathlib.Path, model_path: pathlib.Path, names: dict) -> dict:
    interp = tf.lite.Interpreter(model_path=str(tflite))
    interp.allocate_tensors()
    session = ort.InferenceSession(str(model_path), providers=["CPUExecutionProvider"])
    worst = {}
    for x in test_inputs():
        interp.set_tensor(interp.get_input_details()[0]["index"], x)
        interp.invoke()
        reference = {
            names[d["name"]]: interp.get_tensor(d["index"])
            for d in interp.get_output_details()
        }
        got = dict(zip([o.name for o in session.get_outputs()], session.run(None, {"image": x})))
        for k, v in got.items():
            r = reference[k]
            if k == "segmentation":
                v, r = 0.5 * (1 + np.tanh(0.5 * v)), 0.5 * (1 + np.tanh(0.5 * r))
            worst[k] = max(worst.get(k, 0.0), float(np.abs(v - r).max()))
    for k, w in worst.items():
        status = "ok" if w <= TOLERANCE[k] else "TOO FAR"
        print(f"  {model_path.name}: {k}: max |ONNX - TFLite| = {w:.3g} ({status}, tolerance {TOLERANCE[k]})")
        if w > TOLERANCE[k]:
            sys.exit(f"{model_path}: {k} differs from TFLite by {w}")
    return worst


def sha256(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--wheel", type=pathlib.Path, help="the mediapipe 0.10.14 wheel (else pip download)")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).parent)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        wheel = a.wheel
        if wheel is None:
            subprocess.run(
                [sys.executable, "-m", "pip", "download", "--no-deps", WHEEL, "-d", str(tmp)],
                check=True,
            )
            wheel = next(tmp.glob("mediapipe-*.whl"))
        record = {"source": f"PyPI {WHEEL}: {wheel.name}", "wheel_sha256": sha256(wheel),
                  "tf2onnx": tf2onnx.__version__, "tensorflow": tf.__version__,
                  "onnx": onnx.__version__, "onnxruntime": ort.__version__, "models": {}}
        for member, names, out_name, patch in [
            (SELFIE, SELFIE_NAMES, "selfie_segmentation.onnx", True),
            (POSE, POSE_NAMES, "pose_landmark_full.onnx", False),
        ]:
            tflite = extract(wheel, member, tmp)
            model = convert(tflite)
            replaced = replace_transpose_conv_bias(model) if patch else 0
            if patch and replaced != 1:
                sys.exit(f"{member}: expected one Convolution2DTransposeBias, found {replaced}")
            rename(model, names)
            narrowed = store_half(model)
            onnx.checker.check_model(model)
            path = a.out / out_name
            onnx.save(model, str(path))
            worst = verify(tflite, path, names)
            record["models"][out_name] = {
                "from": member, "tflite_sha256": sha256(tflite), "onnx_sha256": sha256(path),
                "custom_ops_replaced": replaced, "float16_constants": narrowed,
                "max_abs_diff_vs_tflite": worst,
            }
            print(f"{path}: {path.stat().st_size} bytes")
    (a.out / "provenance.json").write_text(json.dumps(record, indent=2) + "\n")
    sums = "".join(f"{m['onnx_sha256']}  {n}\n" for n, m in record["models"].items())
    (a.out / "SHA256SUMS").write_text(sums)


if __name__ == "__main__":
    main()
