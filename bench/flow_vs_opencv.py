#!/usr/bin/env python3
"""Side-by-side benchmark of pgslam's DIS (crate `flow`) and OpenCV's DIS.

Pairs with exact ground truth are built from real TUM frames: frame A, and B = A warped by a
known homography or affine map (seeded), so the flow of every pixel of A is H(p) - p. Both
methods see the same 8-bit PNGs. Reports, per preset, the mean endpoint error over the pixels
whose target stays inside the image, and the median time per pair (640x480).

    pip install opencv-python-headless numpy
    python3 bench/flow_vs_opencv.py [--data DIR] [--pairs 20] [--out /tmp/flow-bench]

DIR defaults to $PGSLAM_DATA/tum/rgbd_dataset_freiburg1_rpy_head240.
"""

import argparse
import json
import os
import pathlib
import statistics
import struct
import subprocess
import sys
import time

import cv2
import numpy as np

RUNS = 5


def random_warp(rng, w, h, perspective):
    """A homography near the identity: rotation about the centre, zoom, shift, (perspective)."""
    a = np.deg2rad(rng.uniform(-4, 4))
    s = rng.uniform(0.95, 1.05)
    tx, ty = rng.uniform(-10, 10, size=2)
    c = np.array([[1, 0, w / 2], [0, 1, h / 2], [0, 0, 1]])
    r = np.array([[s * np.cos(a), -s * np.sin(a), tx], [s * np.sin(a), s * np.cos(a), ty], [0, 0, 1]])
    m = c @ r @ np.linalg.inv(c)
    if perspective:
        m[2, 0], m[2, 1] = rng.uniform(-4e-5, 4e-5, size=2)
    return m


def write_flo(path, uv):
    h, w = uv.shape[:2]
    with open(path, "wb") as f:
        f.write(struct.pack("<fii", 202021.25, w, h))
        f.write(uv.astype("<f4").tobytes())


def make_pairs(data, n, out):
    frames = sorted((data / "rgb").glob("*.png"))
    if not frames:
        sys.exit(f"{data / 'rgb'}: no PNG frames")
    rng = np.random.default_rng(7)
    out.mkdir(parents=True, exist_ok=True)
    lines = []
    for i in range(n):
        src = frames[(i * len(frames)) // n]
        a = cv2.imread(str(src), cv2.IMREAD_COLOR)
        h, w = a.shape[:2]
        m = random_warp(rng, w, h, perspective=i % 2 == 1)
        b = cv2.warpPerspective(a, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
        p = np.stack([xs, ys, np.ones_like(xs)], axis=-1) @ m.T
        tx, ty = p[..., 0] / p[..., 2], p[..., 1] / p[..., 2]
        uv = np.stack([tx - xs, ty - ys], axis=-1).astype(np.float32)
        valid = (tx >= 1) & (ty >= 1) & (tx <= w - 2) & (ty <= h - 2)
        names = [f"a_{i:03}.png", f"b_{i:03}.png", f"gt_{i:03}.flo", f"valid_{i:03}.png"]
        cv2.imwrite(str(out / names[0]), a)
        cv2.imwrite(str(out / names[1]), b)
        write_flo(out / names[2], uv)
        cv2.imwrite(str(out / names[3]), valid.astype(np.uint8) * 255)
        lines.append(" ".join(names))
    (out / "pairs.txt").write_text("\n".join(lines) + "\n")
    return lines


def read_flo(path):
    raw = path.read_bytes()
    tag, w, h = struct.unpack("<fii", raw[:12])
    assert tag == 202021.25, path
    return np.frombuffer(raw[12:], dtype="<f4").reshape(h, w, 2)


def opencv(out, lines):
    results = {}
    for name, preset in [("ultrafast", cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST),
                         ("fast", cv2.DISOPTICAL_FLOW_PRESET_FAST),
                         ("medium", cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)]:
        dis = cv2.DISOpticalFlow_create(preset)
        epe, times = 0.0, []
        for line in lines:
            a, b, gt, valid = line.split()
            g0 = cv2.cvtColor(cv2.imread(str(out / a)), cv2.COLOR_BGR2GRAY)
            g1 = cv2.cvtColor(cv2.imread(str(out / b)), cv2.COLOR_BGR2GRAY)
            for _ in range(RUNS):
                t = time.perf_counter()
                f = dis.calc(g0, g1, None)
                times.append(1e3 * (time.perf_counter() - t))
            mask = cv2.imread(str(out / valid), cv2.IMREAD_GRAYSCALE) > 127
            err = np.linalg.norm(f - read_flo(out / gt), axis=-1)
            epe += float(err[mask].mean())
        results[name] = {"epe": epe / len(lines), "ms_median": statistics.median(times), "pairs": len(lines)}
    return results


def ours(out):
    root = pathlib.Path(__file__).resolve().parent.parent
    cmd = ["cargo", "run", "--quiet", "--release", "-p", "flow", "--example", "flow_eval", "--", str(out)]
    res = subprocess.run(cmd, cwd=root, check=True, capture_output=True, text=True)
    return json.loads(res.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    default = pathlib.Path(os.environ.get("PGSLAM_DATA", "../shared/data")) / "tum/rgbd_dataset_freiburg1_rpy_head240"
    ap.add_argument("--data", type=pathlib.Path, default=default)
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("/tmp/flow-bench"))
    args = ap.parse_args()
    lines = make_pairs(args.data, args.pairs, args.out)
    table = {"opencv": opencv(args.out, lines), "pgslam": ours(args.out),
             "opencv_version": cv2.__version__, "threads": cv2.getNumThreads(), "cpus": os.cpu_count()}
    (args.out / "results.json").write_text(json.dumps(table, indent=2))
    print(f"{len(lines)} pairs of 640x480 TUM frames warped by known homographies/affine maps; "
          f"OpenCV {cv2.__version__} ({cv2.getNumThreads()} threads), {os.cpu_count()} CPUs\n")
    print("| preset | OpenCV DIS EPE (px) | pgslam DIS EPE (px) | OpenCV ms/pair | pgslam ms/pair |")
    print("|---|---|---|---|---|")
    for p in ["ultrafast", "fast", "medium", "accurate"]:
        o, r = table["opencv"].get(p), table["pgslam"][p]
        oe = f"{o['epe']:.3f}" if o else "—"
        ot = f"{o['ms_median']:.1f}" if o else "—"
        print(f"| {p} | {oe} | {r['epe']:.3f} | {ot} | {r['ms_median']:.1f} |")
    print(f"\nresults in {args.out / 'results.json'}")


if __name__ == "__main__":
    main()
