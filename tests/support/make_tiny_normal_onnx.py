#!/usr/bin/python3
"""Writes a tiny ONNX "surface-normal network" for testing vloc-verify --normal-model (no
weights can be downloaded on the build machines):

  image [1, 3, H, W] -> 2x2 average pooling -> 1x1 convolution to 3 channels, zero weights and
    bias (0, 0, -1)                  = "normals" [1, 3, H/2, W/2]

Every pixel gets the normal of a wall facing the camera, (0, 0, -1) in the camera frame: the
shape of a real normal estimator's output, no learned meaning.

  make_tiny_normal_onnx.py OUT.onnx
"""
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

weights = numpy_helper.from_array(np.zeros((3, 3, 1, 1), dtype=np.float32), "w")
bias = numpy_helper.from_array(np.array([0, 0, -1], dtype=np.float32), "b")
nodes = [
    helper.make_node("AveragePool", ["image"], ["pooled"], kernel_shape=[2, 2], strides=[2, 2]),
    helper.make_node("Conv", ["pooled", "w", "b"], ["normals"], kernel_shape=[1, 1]),
]
graph = helper.make_graph(
    nodes, "vloc_tiny_normals",
    [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, "height", "width"])],
    [helper.make_tensor_value_info("normals", TensorProto.FLOAT, [1, 3, "h", "w"])],
    initializer=[weights, bias])
model = helper.make_model(graph, producer_name="vloc-tests",
                          opset_imports=[helper.make_opsetid("", 11)])
model.ir_version = 7
onnx.checker.check_model(model)
onnx.save(model, sys.argv[1])
