#!/usr/bin/env python3
"""The goat-occgen model spec of a GOAT export, and writing it into an ONNX file's metadata.

Torch-free on purpose: the Rust test suite runs this in CI (with only `onnx` installed) and
checks that goat-occgen reads the metadata back and configures its adapter correctly.

GOAT_T's I/O (docs/models.md, GOAT export): RGB / 255, then ImageNet mean/std; H and W
multiples of 16 (1/8 features split into 2x2 windows) and at most 1280 (relative position
embedding max_pos_size=160 at 1/8); GOAT's own evaluation resizes (540x960 -> 576x960) and rescales
disparity by the width ratio, so the spec resizes up to a multiple of 16 rather than padding.
Outputs: positive disparity in input pixels, occlusion probability (1 = occluded).

Usage: python3 goat_spec.py MODEL.onnx    (stamps an existing export in place, atomically)
"""

import json
import os
import sys

METADATA_KEY = "goat_data.spec"
MULTIPLE = 16
MAX_SIDE = 1280


def goat_spec(iters=12, multiple=MULTIPLE, max_side=MAX_SIDE):
    """The spec as a dict (serialised with sorted keys, so the bytes are stable)."""
    return {
        "name": f"goat-t-iters{iters}",
        "inputs": {"kind": "pair", "left": "left", "right": "right"},
        "color": "rgb",
        "range": "imagenet",
        "size": {"policy": "resize", "multiple": multiple, "max_side": max_side},
        "disparity": {"output": "disparity", "channel": 0, "sign": 1.0},
        "occlusion": {"output": "occlusion", "channel": 0},
    }


def stamp(model, spec):
    """Sets (or replaces) the spec in an onnx.ModelProto's metadata_props."""
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"))
    for prop in model.metadata_props:
        if prop.key == METADATA_KEY:
            prop.value = text
            return model
    entry = model.metadata_props.add()
    entry.key = METADATA_KEY
    entry.value = text
    return model


def stamp_file(path, spec):
    """Stamps an ONNX file in place: written to a temporary name, then renamed."""
    import onnx

    model = onnx.load(path, load_external_data=False)
    stamp(model, spec)
    tmp = path + ".tmp"
    onnx.save(model, tmp)
    os.replace(tmp, path)


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip().splitlines()[-1])
    stamp_file(sys.argv[1], goat_spec())
    print(f"{sys.argv[1]}: wrote {METADATA_KEY}")


if __name__ == "__main__":
    main()
