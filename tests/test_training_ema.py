"""Weight averaging (ema_decay) and per-component loss weights: known values, checkpoints, resume."""

import json

import pytest
import torch
from safetensors.torch import load_file

from prgflow.errors import ConfigError
from prgflow.training import TrainConfig, config_from_dict, train
from prgflow.training.ema import WeightAverage
from prgflow.training.losses_hook import supervised_block_loss

TINY = dict(
    arch="vanilla", size="small", warps="PSx1", source="embedded:train", val_source="embedded:train",
    val_pairs=8, batch_size=4, lr=1e-3, steps_per_epoch=5, checkpoint_every=5, log_every=5,
    threads=1, tensorboard=False, seed=5, early_stopping_patience=1000,
)


def test_weight_average_follows_its_closed_form():
    """A weight that jumps from 0 to 1 and stays: after n updates the average is 1 - prod(d_t)."""
    live = torch.nn.Linear(1, 1, bias=False)
    with torch.no_grad():
        live.weight.zero_()
    avg = WeightAverage(live, decay=0.9)
    with torch.no_grad():
        live.weight.fill_(1.0)
    keep = 1.0
    for t in range(1, 40):
        avg.update(live, t)
        keep *= min(0.9, (1 + t) / (10 + t))
        assert avg.model.weight.item() == pytest.approx(1.0 - keep, abs=1e-6)
    assert avg.decay_at(1) == pytest.approx(2 / 11) and avg.decay_at(10_000) == 0.9
    assert not avg.model.weight.requires_grad


def test_weight_average_copies_buffers():
    live = torch.nn.BatchNorm1d(2)
    avg = WeightAverage(live, decay=0.99)
    live.train()
    live(torch.randn(8, 2) * 3 + 5)
    avg.update(live, 1)
    assert torch.equal(avg.model.running_mean, live.running_mean)


def test_component_weights_weigh_each_squared_error():
    target = torch.tensor([[0.1, 0.2, -0.3]])
    pred = torch.tensor([[0.3, 0.2, 0.1]])  # errors 0.2, 0, 0.4
    mask = [torch.ones(3)]
    plain = supervised_block_loss([pred], target, mask, 0.5)
    weighted = supervised_block_loss([pred], target, mask, 0.5, [2.0, 1.0, 1.0])
    assert plain.item() == pytest.approx(0.04 + 0.16)
    assert weighted.item() == pytest.approx(2 * 0.04 + 0.16)
    with pytest.raises(ValueError, match="3 components"):
        supervised_block_loss([pred], target, mask, 0.5, [2.0, 1.0])


def test_bad_ema_and_component_options_are_clear_errors():
    with pytest.raises(ConfigError, match="ema_decay"):
        config_from_dict({"ema_decay": 1.5})
    with pytest.raises(ConfigError, match="component_loss_weights"):
        config_from_dict({"component_loss_weights": [1.0, -2.0, 1.0]})


def test_training_with_averaging_saves_and_resumes_the_average(tmp_path):
    """best.safetensors holds the averaged weights; a resumed run equals an uninterrupted one."""
    common = {**TINY, "ema_decay": 0.8, "component_loss_weights": [2.0, 1.0, 1.0]}
    train(TrainConfig(**{**common, "max_steps": 10, "out_dir": str(tmp_path / "ref")}), progress=False)
    cut = str(tmp_path / "cut")
    train(TrainConfig(**{**common, "max_steps": 10, "stop_at_step": 5, "out_dir": cut}), progress=False)
    train(TrainConfig(**{**common, "max_steps": 10, "out_dir": cut}), resume=True, progress=False)
    for d in ("ref", "cut"):
        last = json.loads((tmp_path / d / "last.json").read_text())
        assert last["step"] == 10 and last["ema"].endswith(".ema.safetensors")
    ref = json.loads((tmp_path / "ref" / "last.json").read_text())
    live = load_file(str(tmp_path / "ref" / ref["weights"]))
    ema = load_file(str(tmp_path / "ref" / ref["ema"]))
    resumed = load_file(str(tmp_path / "cut" / ref["ema"]))
    assert any(not torch.equal(live[k], ema[k]) for k in live), "the average should differ from the live weights"
    for k in ema:
        assert torch.allclose(ema[k], resumed[k], atol=1e-6), f"{k}: the resumed average differs"
    if ref["best_step"] == 10:
        best = load_file(str(tmp_path / "ref" / "best.safetensors"))
        assert all(torch.equal(best[k], ema[k]) for k in ema)
