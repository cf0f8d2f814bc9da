"""The lean ONNX deployment graph (prgflow.deploy.lean_graph) against the network, the other graph and known warps."""

import numpy as np
import pytest
import torch

from prgflow.deploy.graph import DeployNet, separable_warp
from prgflow.deploy.lean_graph import LeanDeployNet, deploy_block, sampling_basis, standardise
from prgflow.deploy.onnx_export import ExportConfig, export_onnx
from prgflow.deploy.quantize import QuantConfig, quantize_model
from prgflow.deploy.runner import RuntimeConfig, network_input, ort_runner
from prgflow.errors import DeployError
from prgflow.models import create_model
from prgflow.models.budget import Widths

torch.set_num_threads(1)


def tiny(warps="Tx2,Sx2", ic=True, resolution=128, in_channels=1, arch="vanilla", seed=0):
    """A small stack whose last layers are re-drawn, so that the warps between blocks are not identities."""
    torch.manual_seed(seed)
    net = create_model(arch, "small", warps, in_channels=in_channels, widths=Widths(4, 8), inverse_compositional=ic,
                       resolution=resolution).eval()
    with torch.no_grad():
        for blk in net.blocks:
            blk[-1].fc2.weight.normal_(0, 0.3)
            blk[-1].fc2.bias.normal_(0, 0.02)
    return net


@pytest.mark.parametrize("warps,ic,resolution,channels", [
    ("Tx2,Sx2", True, 128, 1), ("Tx2,Sx2", True, 64, 1), ("PSx4", True, 128, 1), ("Sx1,Tx1", True, 64, 1),
    ("Tx2,Sx2", False, 128, 1), ("PSx1", True, 64, 1), ("Tx1", True, 128, 1), ("Tx1,Sx1", True, 64, 3),
])
def test_lean_graph_reproduces_the_network(warps, ic, resolution, channels):
    net = tiny(warps, ic, resolution, channels)
    x = torch.rand(3, 2 * channels, 128, 128, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        ref = net(x)[-1]
        got = LeanDeployNet(net)(x)
    assert ref.abs().max() > 0.01  # the warps are not identities
    assert torch.allclose(got, ref, atol=1e-5), float((got - ref).abs().max())


def test_sampling_basis_gives_the_source_coordinate_of_every_row_and_column():
    n, r = 8, 128 / 300
    g = sampling_basis(n, r)
    coords = lambda tx, ty, a: (torch.tensor([[1.0, tx / a, ty / a, 1 / a]]) @ g).reshape(2, n).numpy()  # noqa: E731
    i = np.arange(n)
    assert np.allclose(coords(0, 0, 1), [i, i])  # the identity samples every pixel at its own centre
    # a shift of 2 px along x (crop units: 2 px * (2 / n) * r) samples 2 px to the left along x only
    assert np.allclose(coords(2 * (2 / n) * r, 0, 1), [i, i - 2], atol=1e-5)
    # a zoom by 2 about the centre: output pixel i samples (i + 1/2 - n/2) / 2 + n/2 - 1/2
    assert np.allclose(coords(0, 0, 2), (i + 0.5 - n / 2) / 2 + n / 2 - 0.5)


def test_lean_warp_equals_the_separable_warp_of_the_deploy_graph():
    net = tiny(resolution=64)
    lean = LeanDeployNet(net)
    g = torch.Generator().manual_seed(2)
    img = torch.rand(4, 1, 64, 64, generator=g)
    a = 1 + 0.3 * (torch.rand(4, generator=g) - 0.5)
    t = 0.4 * (torch.rand(4, 2, generator=g) - 0.5)  # crop units
    v = torch.stack([torch.ones(4), t[:, 0] / a, t[:, 1] / a, 1 / a], dim=1)
    ref = separable_warp(img, a, t[:, 0] / net.crop_ratio, t[:, 1] / net.crop_ratio)  # patch units
    assert torch.allclose(lean._warp(img, v), ref, atol=1e-5)


def test_standardise_is_the_networks_unbiased_standardisation_over_sqrt_n_minus_1():
    x = torch.rand(3, 1, 16, 16) * torch.tensor([1.0, 1e-3, 0.0])[:, None, None, None]  # a flat and a near-flat patch
    ref = (x - x.mean(dim=(1, 2, 3), keepdim=True)) / (x.std(dim=(1, 2, 3), keepdim=True) + 1e-3)
    assert torch.allclose(standardise(x, (1, 2, 3), 256) * 255 ** 0.5, ref, atol=1e-5)


def test_deploy_block_undoes_the_input_scale_and_writes_the_increment_where_it_changes_the_warp():
    net = tiny("Tx1,Sx1")
    x = torch.rand(2, 2, 128, 128)
    with torch.no_grad():
        d = net.blocks[0](x)
        got = deploy_block(net.blocks[0], (None, 0, 1, None), 8.0)(x / 8)
    assert torch.equal(got[:, 0], torch.zeros(2)) and torch.equal(got[:, 3], torch.zeros(2))
    assert torch.allclose(got[:, 1:3], d, atol=1e-6)
    with pytest.raises(DeployError, match="RegressionHead"):
        deploy_block(torch.nn.Sequential(torch.nn.Linear(2, 2)), (0,), 1.0)
    with pytest.raises(DeployError, match="gridsample"):
        LeanDeployNet(create_model("vanilla", "small", "Tx1,Y1", widths=Widths(4, 8)))


def test_lean_onnx_graph_has_half_the_nodes_and_keeps_parity(tmp_path):
    net = tiny(resolution=64)
    lean = export_onnx(net, str(tmp_path / "lean.onnx"), 1, ExportConfig(dynamic_batch=True))
    old = export_onnx(net, str(tmp_path / "old.onnx"), 1, ExportConfig(dynamic_batch=True, lean=False))
    nodes = lambda rep: sum(n for op, n in rep.op_types.items() if op != "Constant")  # noqa: E731
    assert nodes(lean) * 1.5 < nodes(old), (lean.op_types, old.op_types)
    assert lean.parity_max_abs < 1e-5 and old.parity_max_abs < 1e-5  # batches 1 and 3
    assert not {"Shape", "ConstantOfShape", "Gather", "Unsqueeze", "Cast"} & set(lean.op_types), lean.op_types
    assert lean.op_types["HardSigmoid"] == lean.op_types["Abs"] == lean.op_types["Transpose"] == 3  # one a warp, three warps
    # both graphs agree with each other through ONNX Runtime on real pairs
    x = network_input(*_frozen_inputs(5))
    a, b = (ort_runner(k, str(tmp_path / f"{k}.onnx"), RuntimeConfig(), "")(x) for k in ("lean", "old"))
    assert np.abs(a - b).max() < 1e-5


def test_lean_graph_quantises_with_and_without_a_float_head(tmp_path):
    import onnx

    net = tiny(resolution=64)
    fp32 = str(tmp_path / "m.onnx")
    export_onnx(net, fp32, 1)
    x = network_input(*_frozen_inputs(32))
    ref = ort_runner("f", fp32, RuntimeConfig(), "")(x)
    for float_head in (False, True):
        q = quantize_model(fp32, 1, QuantConfig(n_pairs=32, batch=16, float_head=float_head), str(tmp_path / f"q{float_head}.onnx"))
        g = onnx.load(q).graph
        quantised = {n.output[0] for n in g.node if n.op_type == "DequantizeLinear"}
        glue = [n for n in g.node if n.op_type == "MatMul"]  # the source coordinates and the warps: float32
        assert len(glue) == 9 and not any(set(n.input) & quantised for n in glue)
        got = ort_runner("q", q, RuntimeConfig(), "")(x)
        # in paper px (scale x 90.5, translation x 64): int8 moves no prediction by half a pixel
        assert np.abs(got - ref)[:, 0].max() * 90.5 < 0.5 and np.abs(got - ref)[:, 1:].max() * 64 < 0.5


def _frozen_inputs(n):
    from prgflow.data import frozen_set

    return frozen_set("gamma1-clean", n=n).inputs(grey=True)


def test_unshared_initializers_give_each_node_its_own_copy(tmp_path):
    import onnx
    from onnx import helper, numpy_helper

    from prgflow.deploy.quantize import unshare_initializers

    zero = numpy_helper.from_array(np.zeros(4, np.float32), "zero")
    nodes = [helper.make_node("Add", ["x", "zero"], ["y"]), helper.make_node("Mul", ["y", "zero"], ["z"])]
    graph = helper.make_graph(nodes, "g", [helper.make_tensor_value_info("x", onnx.TensorProto.FLOAT, [4])],
                              [helper.make_tensor_value_info("z", onnx.TensorProto.FLOAT, [4])], [zero])
    path = str(tmp_path / "shared.onnx")
    onnx.save(helper.make_model(graph), path)
    assert unshare_initializers(path) == 1 and unshare_initializers(path) == 0
    g = onnx.load(path).graph
    assert len({n.input[1] for n in g.node}) == 2 and len(g.initializer) == 2
    assert all(np.array_equal(numpy_helper.to_array(i), np.zeros(4)) for i in g.initializer)
