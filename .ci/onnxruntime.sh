#!/usr/bin/env bash
# Prints the absolute path of a libonnxruntime for the ONNX tests, fetching the PyPI wheel's
# copy once into a cache outside the clone. Exits non-zero when none can be had.
set -euo pipefail
version=1.31.1
cache="${PGSLAM_ORT_CACHE:-/var/tmp/pgslam-ort}"
lib="$cache/libonnxruntime.so.$version"
if [ ! -f "$lib" ]; then
  mkdir -p "$cache"
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  python3 -m pip download --quiet --no-deps "onnxruntime==$version" -d "$tmp" >&2
  (cd "$tmp" && python3 -m zipfile -e onnxruntime-*.whl x >&2)
  cp "$tmp/x/onnxruntime/capi/libonnxruntime.so.$version" "$lib"
fi
echo "$lib"
