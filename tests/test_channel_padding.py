"""prgflow.deploy.channel_padding: the padded graph computes the same function, and only safe tensors widen."""

from __future__ import annotations

import numpy as np
import pytest

onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402

from prgflow.deploy.channel_padding import nchwc_block, pad_channels, round_up  # noqa: E402

RNG = np.random.default_rng(0)


def conv(name: str, src: str, c_in: int, c_out: int, stride: int = 1, group: int = 1):
    w = RNG.normal(0, 0.3, (c_out, c_in // group, 3, 3)).astype(np.float32)
    b = RNG.normal(0, 0.1, c_out).astype(np.float32)
    node = helper.make_node("Conv", [src, f"{name}.w", f"{name}.b"], [name], pads=[1, 1, 1, 1],
                            strides=[stride, stride], group=group)
    return node, [numpy_helper.from_array(w, f"{name}.w"), numpy_helper.from_array(b, f"{name}.b")]


def residual_graph(extra_output: bool = False, concat: bool = False):
    """x [N, 2, 16, 16] -> conv 11 -> relu -> (conv 22 + 1x1-free skip conv 22) -> relu -> flatten -> gemm 5."""
    nodes, inits = [], []
    for node, init in (conv("c0", "x", 2, 11, 2), conv("c1", "r0", 11, 22), conv("skip", "r0", 11, 22)):
        nodes.append(node)
        inits += init
    nodes[1:1] = [helper.make_node("Relu", ["c0"], ["r0"])]
    nodes += [helper.make_node("Add", ["c1", "skip"], ["s"]), helper.make_node("Relu", ["s"], ["r1"])]
    last = "r1"
    if concat:
        nodes.append(helper.make_node("Concat", ["r1", "r1"], ["cat"], axis=1))
        last = "cat"
    width = 44 if concat else 22
    nodes.append(helper.make_node("Flatten", [last], ["f"]))
    w = RNG.normal(0, 0.05, (5, width * 8 * 8)).astype(np.float32)
    inits += [numpy_helper.from_array(w, "g.w"), numpy_helper.from_array(np.zeros(5, np.float32), "g.b")]
    nodes.append(helper.make_node("Gemm", ["f", "g.w", "g.b"], ["y"], transB=1))
    outputs = [helper.make_tensor_value_info("y", TensorProto.FLOAT, [None, 5])]
    if extra_output:
        outputs.append(helper.make_tensor_value_info("r0", TensorProto.FLOAT, [None, 11, 8, 8]))
    graph = helper.make_graph(nodes, "g", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [None, 2, 16, 16])],
                              outputs, inits)
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])


def run(model, x, optimise: bool = False):
    so = ort.SessionOptions()
    so.graph_optimization_level = (ort.GraphOptimizationLevel.ORT_ENABLE_ALL if optimise
                                   else ort.GraphOptimizationLevel.ORT_DISABLE_ALL)
    return ort.InferenceSession(model.SerializeToString(), so, providers=["CPUExecutionProvider"]).run(None, {"x": x})


def widths(model) -> dict[str, int]:
    init = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
    return {n.output[0]: init[n.input[1]].shape[0] for n in model.graph.node if n.op_type == "Conv"}


def test_padding_keeps_the_function_bit_for_bit_and_aligns_every_convolution() -> None:
    model, x = residual_graph(), RNG.random((3, 2, 16, 16), dtype=np.float32)
    before = run(model, x)[0]
    assert pad_channels(model, 16) == 3
    onnx.checker.check_model(model)
    assert widths(model) == {"c0": 16, "c1": 32, "skip": 32}
    init = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
    assert init["c1.w"].shape == (32, 16, 3, 3) and not init["c1.w"][22:].any() and not init["c1.w"][:, 11:].any()
    assert init["g.w"].shape == (5, 32 * 64)
    np.testing.assert_array_equal(run(model, x)[0], before)  # zeros add exactly nothing
    np.testing.assert_allclose(run(model, x, optimise=True)[0], before, atol=1e-5)  # other kernels, other rounding


def test_the_flattened_columns_of_a_new_channel_are_zero_and_the_old_ones_keep_their_place() -> None:
    model = residual_graph()
    w = numpy_helper.to_array(next(t for t in model.graph.initializer if t.name == "g.w")).copy()
    pad_channels(model, 8)
    w8 = numpy_helper.to_array(next(t for t in model.graph.initializer if t.name == "g.w")).reshape(5, 24, 64)
    np.testing.assert_array_equal(w8[:, :22], w.reshape(5, 22, 64))
    assert not w8[:, 22:].any()


def test_a_tensor_the_graph_returns_or_concatenates_keeps_its_width() -> None:
    model = residual_graph(extra_output=True)
    pad_channels(model, 16)
    assert widths(model)["c0"] == 11 and widths(model)["c1"] == 32  # r0 is an output; the 22-wide sum is not
    x = RNG.random((2, 2, 16, 16), dtype=np.float32)
    assert run(model, x)[1].shape == (2, 11, 8, 8)
    model = residual_graph(concat=True)
    before = run(model, x)[0]
    pad_channels(model, 16)
    assert widths(model)["c1"] == 22 and widths(model)["c0"] == 16  # the concatenated sum stays as it was
    np.testing.assert_array_equal(run(model, x)[0], before)


def test_an_aligned_graph_is_left_as_it_is() -> None:
    model = residual_graph()
    pad_channels(model, 16)
    again = model.SerializeToString()
    assert pad_channels(model, 16) == 0 and model.SerializeToString() == again


def test_block_width_follows_the_instruction_set() -> None:
    assert nchwc_block({"avx2", "avx512f"}) == 16 and nchwc_block({"avx2", "fma"}) == 8 and nchwc_block({"sse4_2"}) == 0
    assert [round_up(n, 16) for n in (1, 11, 16, 17, 88)] == [16, 16, 16, 32, 96]


def test_a_weight_two_layers_share_widens_only_for_the_layer_that_pads() -> None:
    w = numpy_helper.from_array(RNG.normal(0, 0.3, (11, 2, 3, 3)).astype(np.float32), "w")
    b = numpy_helper.from_array(RNG.normal(0, 0.1, 11).astype(np.float32), "b")
    g = numpy_helper.from_array(RNG.normal(0, 0.05, (5, 11 * 256)).astype(np.float32), "g")
    nodes = [helper.make_node("Conv", ["x", "w", "b"], ["a"], pads=[1, 1, 1, 1]),  # returned: keeps 11 channels
             helper.make_node("Conv", ["x", "w", "b"], ["c"], pads=[1, 1, 1, 1]),  # feeds the Gemm: may widen
             helper.make_node("Relu", ["c"], ["r"]), helper.make_node("Flatten", ["r"], ["f"]),
             helper.make_node("Gemm", ["f", "g"], ["y"], transB=1)]
    graph = helper.make_graph(nodes, "g", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [None, 2, 16, 16])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [None, 5]),
                               helper.make_tensor_value_info("a", TensorProto.FLOAT, [None, 11, 16, 16])], [w, b, g])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    x = RNG.random((2, 2, 16, 16), dtype=np.float32)
    before = run(model, x)
    assert pad_channels(model, 16) == 1
    assert widths(model) == {"a": 11, "c": 16}
    after = run(model, x)
    np.testing.assert_array_equal(after[0], before[0])
    np.testing.assert_array_equal(after[1], before[1])
