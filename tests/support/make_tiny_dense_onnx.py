#!/usr/bin/python3
"""Writes a tiny ONNX network with two feature-map outputs, for testing the dense-network path
of indoor matching (vloc-extract --feature dense-net, vloc-local-reconstruct --dense-model; no
weights can be downloaded on the build machines):

  image [1, 3, H, W] -> 5x5 convolution to 16 channels (fixed seeded weights, pad 2) -> ReLU
    -> 2x2 average pooling          = "fine"   [1, 16, H/2, W/2]
    -> 4x4 max pooling of "fine"    = "coarse" [1, 16, H/8, W/8]

It stands in for VGG16 conv3 / conv4 (strides 4 and 8) of InLoc: same shape of output, no
learned meaning.

  make_tiny_dense_onnx.py OUT.onnx
"""
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

rng = np.random.default_rng(7)
weights = numpy_helper.from_array(rng.normal(0, 1, (16, 3, 5, 5)).astype(np.float32), "w")
bias = numpy_helper.from_array(np.full(16, 0.05, dtype=np.float32), "b")
nodes = [
    helper.make_node("Conv", ["image", "w", "b"], ["conv"], kernel_shape=[5, 5],
                     pads=[2, 2, 2, 2]),
    helper.make_node("Relu", ["conv"], ["relu"]),
    helper.make_node("AveragePool", ["relu"], ["fine"], kernel_shape=[2, 2], strides=[2, 2]),
    helper.make_node("MaxPool", ["fine"], ["coarse"], kernel_shape=[4, 4], strides=[4, 4]),
]
graph = helper.make_graph(
    nodes, "vloc_tiny_dense",
    [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, "height", "width"])],
    [helper.make_tensor_value_info("coarse", TensorProto.FLOAT, [1, 16, "hc", "wc"]),
     helper.make_tensor_value_info("fine", TensorProto.FLOAT, [1, 16, "hf", "wf"])],
    initializer=[weights, bias])
model = helper.make_model(graph, producer_name="vloc-tests",
                          opset_imports=[helper.make_opsetid("", 11)])
model.ir_version = 7
onnx.checker.check_model(model)
onnx.save(model, sys.argv[1])
