"""Registry-driven tests over every registered network (timm-style)."""

import pytest
import torch

from prgflow.errors import ConfigError
from prgflow.models import REGISTERED, budget_params, count_params, create_model, create_model_from_spec, parse_warps
from prgflow.models.warpconfig import canonical_warps

torch.set_num_threads(1)
SPECS = {s.name: s for s in REGISTERED}


@pytest.fixture(scope="module")
def built():
    cache = {}

    def get(name):
        if name not in cache:
            torch.manual_seed(0)
            cache[name] = create_model_from_spec(SPECS[name])
        return cache[name]

    return get


@pytest.mark.parametrize("name", sorted(SPECS))
def test_shapes_budget_identity(name, built):
    model = built(name)
    spec = SPECS[name]
    n = count_params(model)
    limit = budget_params(spec.size)
    assert n <= limit, f"{name}: {n} params over the {spec.size} budget {limit}"
    assert n >= 0.95 * limit, f"{name}: {n} params leaves more than 5 % of the budget unused"
    model.eval()
    x = torch.rand(2, 2 * spec.in_channels, 128, 128)
    with torch.no_grad():
        preds = model(x)
    assert len(preds) == len(parse_warps(spec.warps))
    for p in preds:
        assert p.shape == (2, 3)
        # zero-initialised last layers: every block starts at the identity increment
        assert torch.count_nonzero(p) == 0


@pytest.mark.parametrize("name", sorted(SPECS))
def test_gradients_reach_every_block(name, built):
    model = built(name)
    model.train()
    # perturb the zero-initialised heads so gradients flow below them
    with torch.no_grad():
        for blk in model.blocks:
            for mod in blk.modules():
                if isinstance(mod, torch.nn.Linear) and not mod.weight.any():
                    mod.weight.normal_(0, 0.01)
    x = torch.rand(2, 2 * SPECS[name].in_channels, 128, 128)
    target = torch.tensor([[0.1, 0.05, -0.05], [-0.1, -0.05, 0.05]])
    loss = sum(((p - target) ** 2).sum() for p in model(x))
    model.zero_grad()
    loss.backward()
    for k, blk in enumerate(model.blocks):
        first_conv = next(m for m in blk.modules() if isinstance(m, torch.nn.Conv2d))
        assert first_conv.weight.grad is not None and first_conv.weight.grad.abs().sum() > 0, f"block {k} gets no gradient"
    # re-zero so other tests see identity models
    with torch.no_grad():
        for blk in model.blocks:
            for mod in blk.modules():
                if isinstance(mod, torch.nn.Linear) and mod.out_features <= 3:
                    mod.weight.zero_()


def _set_head_bias(model, values):
    """Make block k output a constant increment ``values[k]`` (test helper)."""
    with torch.no_grad():
        for blk, v in zip(model.blocks, values):
            head = [m for m in blk.modules() if isinstance(m, torch.nn.Linear)][-1]
            head.weight.zero_()
            head.bias.copy_(torch.tensor(v))


def test_ic_composition_known_increments():
    model = create_model("vanilla", "small", "Tx1,Sx1")
    model.eval()
    _set_head_bias(model, [[0.1, -0.05], [0.2]])
    with torch.no_grad():
        preds = model(torch.rand(1, 2, 128, 128))
    # H = S(0.2) @ T(0.1, -0.05): s = 0.2, t = 1.2 * (0.1, -0.05)
    assert torch.allclose(preds[0], torch.tensor([[0.0, 0.1, -0.05]]), atol=1e-6)
    assert torch.allclose(preds[1], torch.tensor([[0.2, 0.12, -0.06]]), atol=1e-6)


def test_rawstack_differs_from_ic_only_after_first_block():
    torch.manual_seed(0)
    ic = create_model("vanilla", "small", "Tx2,Sx2")
    raw = create_model("vanilla", "small", "Tx2,Sx2", inverse_compositional=False)
    with torch.no_grad():
        for m in (ic,):
            for blk in m.blocks:
                for mod in blk.modules():
                    if isinstance(mod, torch.nn.Linear):
                        mod.weight.normal_(0, 0.05)
            head = [mod for mod in m.blocks[0].modules() if isinstance(mod, torch.nn.Linear)][-1]
            head.bias.copy_(torch.tensor([0.1, 0.05]))  # block 1 moves the estimate: IC warps P1
    raw.load_state_dict(ic.state_dict())
    ic.eval(), raw.eval()
    x = torch.rand(2, 2, 128, 128)
    with torch.no_grad():
        a, b = ic(x), raw(x)
    assert torch.allclose(a[0], b[0])  # block 1 sees the same raw stack in both
    assert not torch.allclose(a[1], b[1], atol=1e-5)  # block 2 sees a warped P1 only in IC


def test_ic_block_sees_p1_warped_by_current_estimate():
    """Block 2's input is P1 resampled by block 1's estimate (patch coordinates)."""
    model = create_model("vanilla", "small", "Tx1,Tx1")
    model.eval()
    _set_head_bias(model, [[10 / 150, 0.0], [0.0, 0.0]])  # crop units: 10 px right in patch pixels
    seen = {}

    def grab(_module, inp, _out):
        seen["x"] = inp[0].clone()

    model.blocks[1].register_forward_hook(grab)
    img = torch.zeros(1, 1, 128, 128)
    img[0, 0, 60:68, 40:48] = 1.0
    x = torch.cat([img, img], dim=1)
    with torch.no_grad():
        model(x)
    warped = seen["x"][0, 0]  # blocks see standardised patches: the square is the bright part
    cols = torch.nonzero(warped > warped.mean() + warped.std())[:, 1].float()
    # one crop-normalised unit is 150 px, the patch is cut from the crop without resizing
    assert abs(cols.mean().item() - (43.5 + 10.0)) < 0.6


def test_detach_warps_stops_the_later_losses_at_the_warp():
    """With ``detach_warps`` block 1's weights get no gradient from block 2's increment (which
    depends on block 1 only through the warp of block 2's input); without it they do.  The
    forward pass is the same either way."""
    torch.manual_seed(0)
    model = create_model("vanilla", "small", "Tx1,Tx1")
    with torch.no_grad():
        for mod in model.modules():
            if isinstance(mod, torch.nn.Linear):
                mod.weight.normal_(0, 0.002)  # small increments: the warped patch stays in view
    texture = torch.nn.functional.avg_pool2d(torch.rand(2, 1, 136, 136), 9, stride=1)
    x = torch.cat([texture, torch.roll(texture, 3, dims=-1)], dim=1)
    head1 = model.blocks[0][-1].fc2
    grad, out = {}, {}
    model.train()
    for detach in (False, True):
        model.detach_warps = detach
        model.zero_grad()
        preds = model(x)
        out[detach] = preds[1].detach()
        (preds[1] - preds[0]).sum().backward()  # translations compose by addition: block 2's increment
        grad[detach] = head1.weight.grad.abs().sum().item()
    assert grad[False] > 0
    assert grad[True] == 0
    assert torch.equal(out[False], out[True])


@pytest.mark.parametrize("spec", ["Tx2,Sx2", "T2S2", "PSx4", "Sx1,Tx1", "PS1"])
def test_warp_strings(spec):
    kinds = parse_warps(spec)
    assert canonical_warps(canonical_warps(spec)) == canonical_warps(spec)
    assert len(kinds) in (1, 2, 4)


@pytest.mark.parametrize("bad", ["", "Q2", "Tx2,,Zx1", "x2", "Tx"])
def test_bad_warp_strings(bad):
    with pytest.raises(ConfigError, match="warp configuration"):
        parse_warps(bad)


def test_bad_size_and_arch():
    with pytest.raises(ConfigError, match="size"):
        create_model("vanilla", "medium", "PSx1")
    with pytest.raises(ConfigError, match="architecture"):
        create_model("alexnet", "large", "PSx1")


@pytest.mark.parametrize("name", ["resnet4-t2s2-small", "shufflenet4-t2s2-small", "squeezenet4-t2s2-small"])
def test_onnx_export(name, tmp_path, built):
    onnx = pytest.importorskip("onnx")
    model = built(name)
    model.eval()
    path = tmp_path / "m.onnx"
    x = torch.rand(1, 2, 128, 128)
    torch.onnx.export(model, (x,), str(path), opset_version=17, dynamo=False)
    onnx.checker.check_model(str(path))


@pytest.mark.parametrize("arch", ["vanilla", "resnet", "squeezenet", "mobilenet", "shufflenet"])
def test_every_input_row_and_column_reaches_a_block_output(arch):
    """Structural receptive field: no input row or column may be skipped by a strided 1x1 convolution.

    (The SqueezeNet block once put its stride on the fire module's 1x1 squeeze:
    after the stride-2 stem that reads every fourth row and column, and 33 of the
    128 input rows never reached the output.)  Random weights, eval-mode BN, a
    non-zero last layer: a gradient of exactly zero at a whole row can only be structural.
    """
    import prgflow.models.blocks  # noqa: F401  (registers the blocks)
    from prgflow.models.blocks.registry import BLOCKS

    torch.manual_seed(0)
    block = BLOCKS.get(arch)(2, 2, 8, 16).eval()
    torch.nn.init.normal_(block[-1].fc2.weight)
    x = torch.randn(1, 2, 128, 128, requires_grad=True)
    block(x).sum().backward()
    reach = x.grad.abs().sum(dim=(0, 1))
    assert (reach.sum(dim=1) > 0).all(), f"input rows never reach the output: {(reach.sum(dim=1) == 0).nonzero().flatten().tolist()}"
    assert (reach.sum(dim=0) > 0).all(), "input columns never reach the output"
