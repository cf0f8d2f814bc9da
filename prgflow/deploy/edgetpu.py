"""Which operators of an exported PRGFlow graph would not run on a Coral Edge TPU.

Source of the supported list: Coral, "TensorFlow models on the Edge TPU",
section "Supported operations" (coral.ai/docs/edgetpu/models-intro/#supported-operations),
plus its general requirements: every tensor fully int8-quantised, static shapes,
and "if a tensor has more than 3 dimensions, then only the 3 innermost dimensions
may have a size greater than 1".

Two readings are offered: from a real ``.tflite`` file (its builtin op names,
when the ``tflite`` extra is installed), or from the ONNX graph, mapping each
ONNX op to the TFLite builtin that a converter emits for it (``ONNX_TO_TFLITE``,
our mapping; ops with no Edge TPU equivalent map to ``None``).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from prgflow.errors import DeployError
from prgflow.optional import require

# Coral "Supported operations" table (TFLite builtin names)
EDGETPU_SUPPORTED: frozenset[str] = frozenset({
    "ADD", "AVERAGE_POOL_2D", "CONCATENATION", "CONV_2D", "DEPTHWISE_CONV_2D", "EXPAND_DIMS", "FULLY_CONNECTED",
    "L2_NORMALIZATION", "LOGISTIC", "LSTM", "MAXIMUM", "MAX_POOL_2D", "MEAN", "MINIMUM", "MUL", "PACK", "PAD",
    "PRELU", "QUANTIZE", "REDUCE_MAX", "REDUCE_MIN", "RELU", "RELU6", "RELU_N1_TO_1", "RESHAPE", "RESIZE_BILINEAR",
    "RESIZE_NEAREST_NEIGHBOR", "RSQRT", "SLICE", "SOFTMAX", "SPACE_TO_DEPTH", "SPLIT", "SQUARED_DIFFERENCE",
    "SQUEEZE", "STRIDED_SLICE", "SUB", "SUM", "TANH", "TRANSPOSE", "TRANSPOSE_CONV",
})

# ONNX op -> the TFLite builtin a converter emits (None: nothing the Edge TPU list covers)
ONNX_TO_TFLITE: dict[str, str | None] = {
    "Conv": "CONV_2D", "Gemm": "FULLY_CONNECTED", "Relu": "RELU", "Add": "ADD", "Sub": "SUB", "Mul": "MUL",
    "Div": "DIV", "Reciprocal": "DIV", "Abs": "ABS", "MatMul": "BATCH_MATMUL", "Concat": "CONCATENATION", "Reshape": "RESHAPE",
    "Flatten": "RESHAPE", "Transpose": "TRANSPOSE", "MaxPool": "MAX_POOL_2D", "AveragePool": "AVERAGE_POOL_2D",
    "GlobalAveragePool": "MEAN", "ReduceMean": "MEAN", "Slice": "STRIDED_SLICE", "Split": "SPLIT",
    "Unsqueeze": "EXPAND_DIMS", "Squeeze": "SQUEEZE", "Clip": "RELU6", "Sigmoid": "LOGISTIC", "Tanh": "TANH",
    "Softmax": "SOFTMAX", "Pad": "PAD", "Max": "MAXIMUM", "Min": "MINIMUM", "Gather": "GATHER", "Cast": "CAST",
    "Floor": "FLOOR", "Shape": "SHAPE", "Expand": "BROADCAST_TO", "Equal": "EQUAL", "Where": "SELECT_V2",
    "Neg": "NEG", "Pow": "POW", "Sqrt": "SQRT", "ScatterND": "SCATTER_ND", "Einsum": "BATCH_MATMUL",
    "GridSample": None, "Constant": "", "Identity": "", "BatchNormalization": "",  # "" = folded away / no op
    "QuantizeLinear": "QUANTIZE", "DequantizeLinear": "DEQUANTIZE",
}


@dataclass(frozen=True)
class EdgeTPUReport:
    model: str
    source: str  # "tflite" (real converted file) or "onnx-mapped"
    unsupported: dict[str, int]  # op -> count
    notes: tuple[str, ...]

    @property
    def fully_mappable(self) -> bool:
        return not self.unsupported and not self.notes


def unsupported_tflite(ops: list[str] | Counter) -> dict[str, int]:
    counts = Counter(ops)
    return {op: n for op, n in sorted(counts.items()) if op not in EDGETPU_SUPPORTED and op != "DEQUANTIZE"}


def report_from_onnx(model_name: str, onnx_path: str) -> EdgeTPUReport:
    """Map the ONNX graph's ops to TFLite builtins and check them and the tensor-rank rule."""
    onnx = require("onnx", "the Edge TPU report of an ONNX graph", DeployError)

    m = onnx.shape_inference.infer_shapes(onnx.load(onnx_path))
    mapped: Counter = Counter()
    notes = []
    for node in m.graph.node:
        tfl = ONNX_TO_TFLITE.get(node.op_type, f"?{node.op_type}")
        if tfl is None:
            mapped[f"{node.op_type} (no TFLite builtin)"] += 1
        elif tfl:
            mapped[tfl] += 1
        if node.op_type == "Conv":
            group = next((a.i for a in node.attribute if a.name == "group"), 1)
            if group > 1 and not _is_depthwise(m, node, group):
                notes.append("grouped (non-depthwise) convolution: no Edge TPU mapping is documented")
    for vi in m.graph.value_info:
        dims = [d.dim_value for d in vi.type.tensor_type.shape.dim]
        if sum(d > 1 for d in dims) > 3:
            notes.append(f"tensor of shape {dims}: more than 3 non-unit dimensions (e.g. a channel shuffle)")
        elif any(d > 1 for d in dims[:-3]):
            notes.append(f"tensor of shape {dims}: a non-unit dimension outside the 3 innermost (e.g. a 5-D reshape)")
    return EdgeTPUReport(model_name, "onnx-mapped", unsupported_tflite(mapped), tuple(sorted(set(notes))))


def _is_depthwise(m, node, group: int) -> bool:
    w = next((i for i in m.graph.initializer if i.name == node.input[1]), None)
    return w is not None and len(w.dims) == 4 and w.dims[1] == 1 and w.dims[0] == group


def report_from_tflite(model_name: str, ops: list[str], io: tuple[str, str] = ("int8", "int8"),
                       float_ops: tuple[str, ...] = ()) -> EdgeTPUReport:
    """``ops``: the file's builtin operators; ``io``: its input and output element types
    (prgflow.deploy.tflite.io_types); ``float_ops``: operators left in float32 inside it."""
    notes = []
    if io != ("int8", "int8") and io != ("uint8", "uint8"):
        notes.append(f"graph input {io[0]}, output {io[1]}: the compiler wants 8-bit integers at both ends")
    if float_ops:
        notes.append(f"left in float32 inside the file (a DEQUANTIZE/QUANTIZE pair around each): {', '.join(float_ops)}")
    return EdgeTPUReport(model_name, "tflite", unsupported_tflite(ops), tuple(notes))
