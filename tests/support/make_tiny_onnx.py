#!/usr/bin/python3
"""Writes a tiny ONNX network for testing vloc-extract --feature learned (no weights can be
downloaded on the build machines): image [1, 3, H, W] -> 1x1 convolution with weights 2 * I
and bias (0, 0, 1) -> global average pooling -> flatten -> descriptor [1, 3]. Its output is
2 * (per-channel mean of the preprocessed image) + (0, 0, 1), so a test can compute it by hand.

  make_tiny_onnx.py OUT.onnx
"""
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

weights = numpy_helper.from_array((2.0 * np.eye(3, dtype=np.float32)).reshape(3, 3, 1, 1), "w")
bias = numpy_helper.from_array(np.array([0.0, 0.0, 1.0], dtype=np.float32), "b")
nodes = [
    helper.make_node("Conv", ["image", "w", "b"], ["conv"], kernel_shape=[1, 1]),
    helper.make_node("GlobalAveragePool", ["conv"], ["pooled"]),
    helper.make_node("Flatten", ["pooled"], ["descriptor"], axis=1),
]
graph = helper.make_graph(
    nodes, "vloc_tiny_descriptor",
    [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, "height", "width"])],
    [helper.make_tensor_value_info("descriptor", TensorProto.FLOAT, [1, 3])],
    initializer=[weights, bias])
model = helper.make_model(graph, producer_name="vloc-tests",
                          opset_imports=[helper.make_opsetid("", 11)])
model.ir_version = 7
onnx.checker.check_model(model)
onnx.save(model, sys.argv[1])
