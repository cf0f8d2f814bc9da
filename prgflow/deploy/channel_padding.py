"""Zero-pad the channels of an ONNX graph's convolutions to the CPU's blocked layout (ONNX Runtime's NCHWc).

ONNX Runtime runs a convolution in its fast blocked ``NCHWc`` kernels only when the input's channels are
fewer than the block or a multiple of it (its ``NchwcTransformer``; the block is 16 floats where the CPU has
AVX-512F, 8 with AVX2 alone: MLAS ``MlasNchwcGetBlockSize``). ResNet4's widths (11, 22, 44, 88 channels)
are neither on an AVX-512 host, so most of its convolutions fall back to im2col + SGEMM with a layout
conversion around each (docs/deployment.md, "A host without VNNI / AMX").

:func:`pad_channels` rewrites the graph so that every convolution that feeds only convolutions, element-wise
``Relu`` / ``LeakyRelu`` / ``Add`` and ``Flatten -> Gemm`` has ``multiple``-aligned output channels: the new
filters and biases are zeros, so the new channels are exactly zero through ReLU, the residual sums and the
convolutions that read them (their new input weights are zeros too), and the ``Gemm`` after ``Flatten`` gets
zero columns where the new channels land. The output is the same function (float rounding aside: the
export's parity check measures it); a tensor that reaches anything else (a graph output, a concatenation, a
depthwise convolution, a pooling of the channels) keeps its width, and so does every tensor tied to it.

Convention: ONNX ``Conv`` weights are ``[C_out, C_in / group, kH, kW]``; ``Flatten`` of ``[N, C, H, W]`` is
channel-major, so channel ``c`` owns columns ``c H W .. (c + 1) H W - 1`` of the ``Gemm``'s ``[N_out, C H W]``
weight (``transB = 1``).
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from prgflow.errors import DeployError

ELEMENTWISE = frozenset({"Relu", "LeakyRelu", "Add"})  # ops a zero channel passes through as zero


def nchwc_block(flags: set[str]) -> int:
    """ONNX Runtime's blocked-layout width on a CPU with ``flags`` (/proc/cpuinfo names); 0 where it has none."""
    return 16 if "avx512f" in flags else 8 if "avx2" in flags else 0


def round_up(n: int, multiple: int) -> int:
    return -(-n // multiple) * multiple


def pad_channels(model, multiple: int) -> int:
    """Pad ``model`` (an ``onnx.ModelProto``, changed in place) as the module docstring says; returns how many
    convolutions gained output channels."""
    from onnx import numpy_helper

    if multiple < 1:
        raise DeployError(f"channel multiple must be >= 1, got {multiple}")
    graph = model.graph
    init = {t.name: t for t in graph.initializer}
    _unshare_weights(graph, init)
    consumers: dict[str, list] = defaultdict(list)
    for node in graph.node:
        for name in node.input:
            consumers[name].append(node)
    producer = {out: node for node in graph.node for out in node.output}
    outputs = {o.name for o in graph.output}

    def array(name: str) -> np.ndarray:
        return numpy_helper.to_array(init[name])

    def plain_conv(node) -> bool:
        group = next((a.i for a in node.attribute if a.name == "group"), 1)
        weights = [name for name in node.input[1:] if name]
        return node.op_type == "Conv" and group == 1 and bool(weights) and all(name in init for name in weights)

    # tensors tied together by element-wise ops carry one channel count: group them (union-find on names)
    parent: dict[str, str] = {}

    def find(t: str) -> str:
        while parent.setdefault(t, t) != t:
            parent[t] = parent[parent[t]]
            t = parent[t]
        return t

    for node in graph.node:
        if node.op_type in ELEMENTWISE:
            for name in node.input:
                if name not in init:
                    parent[find(name)] = find(node.output[0])
    members: dict[str, list[str]] = defaultdict(list)
    for node in graph.node:
        for name in (*node.input, *node.output):
            if name and name not in init:
                members[find(name)].append(name)

    def flatten_gemm(node):
        """The Gemm a Flatten feeds, when that is its only use and the Gemm's weight is a transposed constant."""
        users = consumers[node.output[0]]
        if node.op_type != "Flatten" or len(users) != 1 or node.output[0] in outputs:
            return None
        gemm = users[0]
        trans_b = next((a.i for a in gemm.attribute if a.name == "transB"), 0)
        ok = gemm.op_type == "Gemm" and gemm.input[0] == node.output[0] and gemm.input[1] in init and trans_b == 1
        return gemm if ok else None

    padded_convs = 0
    for root, names in members.items():
        names = list(dict.fromkeys(names))
        makers = [producer.get(n) for n in names]
        if any(m is None or not (plain_conv(m) or (m.op_type in ELEMENTWISE and not any(i in init for i in m.input)))
               for m in makers):
            continue  # a graph input, a constant operand, or a tensor something else makes
        convs = [m for m in makers if m.op_type == "Conv"]
        widths = {array(c.input[1]).shape[0] for c in convs}
        if len(widths) != 1:
            continue
        (width,) = widths
        target = round_up(width, multiple)
        if target == width or any(n in outputs for n in names):
            continue
        uses = [u for n in names for u in consumers[n]]
        readers = [u for u in uses if u.op_type not in ELEMENTWISE]
        if not all((plain_conv(u) and u.input[0] in names) or flatten_gemm(u) is not None for u in readers):
            continue
        if any(u.op_type in ELEMENTWISE and find(u.output[0]) != root for u in uses):
            continue
        for conv in convs:
            w, extra = array(conv.input[1]), target - width
            pad_w = np.concatenate([w, np.zeros((extra, *w.shape[1:]), w.dtype)])
            init[conv.input[1]].CopyFrom(numpy_helper.from_array(pad_w, conv.input[1]))
            if len(conv.input) > 2 and conv.input[2]:
                b = array(conv.input[2])
                init[conv.input[2]].CopyFrom(numpy_helper.from_array(np.concatenate([b, np.zeros(extra, b.dtype)]),
                                                                     conv.input[2]))
            padded_convs += 1
        for reader in readers:
            if reader.op_type == "Conv":
                w = array(reader.input[1])
                pad_w = np.concatenate([w, np.zeros((w.shape[0], target - w.shape[1], *w.shape[2:]), w.dtype)], 1)
                init[reader.input[1]].CopyFrom(numpy_helper.from_array(pad_w, reader.input[1]))
            else:
                gemm = flatten_gemm(reader)
                w = array(gemm.input[1])
                if w.shape[1] % width:
                    raise DeployError(f"{gemm.name}: {w.shape[1]} columns are not {width} channels x H x W")
                per = w.shape[1] // width
                w3 = w.reshape(w.shape[0], width, per)
                w3 = np.concatenate([w3, np.zeros((w.shape[0], target - width, per), w.dtype)], 1)
                init[gemm.input[1]].CopyFrom(numpy_helper.from_array(w3.reshape(w.shape[0], -1), gemm.input[1]))
    # shapes recorded during export are stale now: ONNX Runtime infers them again
    del graph.value_info[:]
    return padded_convs


def _unshare_weights(graph, init: dict) -> None:
    """Give every Conv / Gemm its own copy of a weight or bias that other inputs use too (exporters share equal
    constants, e.g. two zero biases), so that widening one layer never changes another."""
    uses: dict[str, int] = defaultdict(int)
    for node in graph.node:
        for name in node.input:
            uses[name] += 1
    for node in graph.node:
        if node.op_type not in ("Conv", "Gemm"):
            continue
        for i, name in enumerate(node.input[1:], 1):
            if name in init and uses[name] > 1:
                copy = graph.initializer.add()
                copy.CopyFrom(init[name])
                copy.name = f"{name}.{node.output[0]}.{i}"
                init[copy.name] = copy
                node.input[i] = copy.name
                uses[name] -= 1


def pad_onnx_file(src: str, dst: str, multiple: int) -> int:
    """:func:`pad_channels` of the graph at ``src``, written to ``dst`` (atomically); returns the count."""
    import onnx

    from prgflow.io_utils import atomic_path

    model = onnx.load(src)
    count = pad_channels(model, multiple)
    with atomic_path(dst) as tmp:
        onnx.save(model, tmp)
    return count
