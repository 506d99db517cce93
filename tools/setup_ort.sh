#!/usr/bin/env bash
# Installs the ONNX Runtime shared library that goat-occgen flip loads at run time (ort's
# load-dynamic: nothing is linked at build time). pip puts the onnxruntime wheel into .ort/;
# the library is .ort/onnxruntime/capi/libonnxruntime.so.*. `--gpu` installs onnxruntime-gpu
# (the CUDA execution provider; needs CUDA 12 and cuDNN 9 on the machine).
set -euo pipefail
cd "$(dirname "$0")/.."
VERSION=1.32.0
PACKAGE=onnxruntime
if [[ "${1:-}" == "--gpu" ]]; then PACKAGE=onnxruntime-gpu; fi
if ls .ort/onnxruntime/capi/libonnxruntime.so* >/dev/null 2>&1 && [[ -f .ort/.package && "$(cat .ort/.package)" == "$PACKAGE==$VERSION" ]]; then
  exit 0
fi
rm -rf .ort.tmp
python3 -m pip install --quiet --disable-pip-version-check --no-deps --target .ort.tmp "$PACKAGE==$VERSION"
echo "$PACKAGE==$VERSION" > .ort.tmp/.package
rm -rf .ort && mv .ort.tmp .ort
echo "ONNX Runtime: $(ls .ort/onnxruntime/capi/libonnxruntime.so*)"
