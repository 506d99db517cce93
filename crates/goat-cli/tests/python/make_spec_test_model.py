"""A tiny stand-in for a GOAT export, stamped by tools/export_goat/goat_spec.py.

Inputs `left`, `right` [1, 3, H, W]; outputs `disparity` = the left image's first channel and
`occlusion` = the right image's second channel, as the model receives them. The Rust test feeds
known pixels and checks that what comes back is exactly what the spec's normalisation and size
policy make of them.  Usage: python3 make_spec_test_model.py OUT.onnx
"""

import os
import sys

import onnx
from onnx import TensorProto, helper

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "..", "..", "tools", "export_goat"))
import goat_spec  # noqa: E402

i64 = lambda name, v: helper.make_tensor(name, TensorProto.INT64, [len(v)], v)  # noqa: E731
nodes = [
    helper.make_node("Slice", ["left", "s0", "s1", "ax"], ["disparity"]),
    helper.make_node("Slice", ["right", "s1", "s2", "ax"], ["occlusion"]),
]
graph = helper.make_graph(
    nodes,
    "goat_stand_in",
    [
        helper.make_tensor_value_info("left", TensorProto.FLOAT, [1, 3, "H", "W"]),
        helper.make_tensor_value_info("right", TensorProto.FLOAT, [1, 3, "H", "W"]),
    ],
    [
        helper.make_tensor_value_info("disparity", TensorProto.FLOAT, [1, 1, "H", "W"]),
        helper.make_tensor_value_info("occlusion", TensorProto.FLOAT, [1, 1, "H", "W"]),
    ],
    initializer=[i64("s0", [0]), i64("s1", [1]), i64("s2", [2]), i64("ax", [1])],
)
model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8)
goat_spec.stamp(model, goat_spec.goat_spec())
onnx.checker.check_model(model)
onnx.save(model, sys.argv[1])
