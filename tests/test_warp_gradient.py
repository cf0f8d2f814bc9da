"""The per-path split of a block's gradient (prgflow.training.warp_gradient) against direct gradients."""

import json

import pytest
import torch

from prgflow.cli.main import main
from prgflow.models import create_model
from prgflow.training.losses_hook import supervised_block_loss, supervised_block_terms
from prgflow.training.warp_gradient import block_gradient_vectors, block_gradients


def _pair_batch(n: int = 2) -> tuple[torch.Tensor, torch.Tensor]:
    torch.manual_seed(1)
    texture = torch.nn.functional.avg_pool2d(torch.rand(n, 1, 136, 136), 9, stride=1)
    x = torch.cat([texture, torch.roll(texture, 3, dims=-1)], dim=1)
    target = torch.tensor([[0.0, 0.02, -0.01]]).repeat(n, 1)
    return x, target


def _small_increments(model: torch.nn.Module) -> torch.nn.Module:
    with torch.no_grad():
        for mod in model.modules():
            if isinstance(mod, torch.nn.Linear):
                mod.weight.normal_(0, 0.002)  # the warped patch stays in view
    return model


def _flat_grad(loss: torch.Tensor, params: list[torch.Tensor]) -> torch.Tensor:
    grads = torch.autograd.grad(loss, params, allow_unused=True)
    return torch.cat([(g if g is not None else torch.zeros_like(p)).reshape(-1) for g, p in zip(grads, params)])


def test_the_terms_add_up_to_the_training_loss():
    torch.manual_seed(0)
    model = create_model("vanilla", "small", "Tx2,Sx2").train()
    x, target = _pair_batch()
    preds = model(x)
    masks = model.component_masks()
    terms = supervised_block_terms(preds, target, masks, 0.5)
    assert len(terms) == 4
    assert torch.allclose(sum(terms), supervised_block_loss(preds, target, masks, 0.5))


def test_the_three_paths_add_up_to_the_whole_gradient():
    torch.manual_seed(0)
    model = _small_increments(create_model("vanilla", "small", "Tx2,Sx2"))
    x, target = _pair_batch()
    split = block_gradient_vectors(model, x, target, block_weight=0.5)
    assert len(split) == 3  # every block but the last
    work = model.train()
    for k, g in enumerate(split):
        model.detach_warps = False
        preds = work(x)
        whole = _flat_grad(supervised_block_loss(preds, target, work.component_masks(), 0.5),
                           list(work.blocks[k].parameters()))
        assert torch.allclose(g["own"] + g["composition"] + g["warp"], whole, atol=1e-7, rtol=1e-4)
        assert g["warp"].norm() > 0


def test_the_composition_path_of_two_translations_is_their_sum():
    """Tx1,Tx1: H_2's translation is t_1 + t_2, so with the warp detached block 2's term reaches
    block 1 only as || t_1 + t_2 - t ||^2 with t_2 held fixed."""
    torch.manual_seed(0)
    model = _small_increments(create_model("vanilla", "small", "Tx1,Tx1"))
    x, target = _pair_batch()
    g = block_gradient_vectors(model, x, target, block_weight=0.5)[0]
    model.train()
    model.detach_warps = True
    preds = model(x)
    t2 = (preds[1] - preds[0]).detach()  # block 2's increment (translations compose by addition)
    diff = (preds[0] + t2 - target)[:, 1:]
    expected = _flat_grad((diff * diff).sum(dim=1).mean(), list(model.blocks[0].parameters()))
    assert torch.allclose(g["composition"], expected, atol=1e-8, rtol=1e-4)


def test_without_warps_between_blocks_the_warp_path_is_zero():
    torch.manual_seed(0)
    model = _small_increments(create_model("vanilla", "small", "Tx2,Sx2", inverse_compositional=False))
    x, target = _pair_batch()
    rows = block_gradients(model, [(x, target)])
    assert all(r.warp == 0 and r.own > 0 and r.composition > 0 for r in rows)


def test_the_callers_model_is_left_as_it_was():
    torch.manual_seed(0)
    model = create_model("vanilla", "small", "Tx2,Sx2").eval()
    before = {k: v.clone() for k, v in model.state_dict().items()}
    block_gradients(model, [_pair_batch()])
    assert not model.training and not model.detach_warps
    assert all(torch.equal(before[k], v) for k, v in model.state_dict().items())


def test_cli_prints_and_writes_the_split(tmp_path, capsys):
    """At initialisation every head is zero (prgflow.models.layers), so the later blocks are blind
    to their input and the warp path is exactly zero; the own term is not."""
    out = tmp_path / "wg.json"
    assert main(["warp-gradient", "resnet4-t2s2-small", "--init", "--batches", "1", "--batch-size", "2",
                 "--source", "procedural:4", "--json", str(out)]) == 0
    assert "| 3 |" in capsys.readouterr().out
    rows = json.loads(out.read_text())["rows"]
    assert [r["block"] for r in rows] == [1, 2, 3]
    assert all(r["warp"] == 0 for r in rows)
    assert rows[0]["own"] > 0


@pytest.mark.parametrize("bad", [["--batches", "0"], ["--batch-size", "0"]])
def test_cli_rejects_empty_batches(bad, capsys):
    assert main(["warp-gradient", "resnet4-t2s2-small", "--init", *bad]) == 2
    assert "must be an integer >= 1" in capsys.readouterr().err
