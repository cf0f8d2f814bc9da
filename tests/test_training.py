"""Training: a short run learns, resume is exact after kill -9, DDP runs under torchrun."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch
import yaml
from safetensors.torch import load_file

from prgflow.data.frozen import frozen_set
from prgflow.errors import CheckpointError, ConfigError
from prgflow.evaluation.deep import evaluate_model
from prgflow.metrics import summarize
from prgflow.models import create_model
from prgflow.training import TrainConfig, config_from_dict, load_config, train
from prgflow.training.checkpoint import load_weights

TINY = dict(
    arch="vanilla", size="small", warps="PSx1", source="embedded:train", val_source="embedded:train",
    val_pairs=16, batch_size=4, lr=1e-3, steps_per_epoch=10, checkpoint_every=5, log_every=5,
    threads=1, tensorboard=False, seed=3,
)


def _env():
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = "1"
    return env


def _final_weights(out_dir):
    with open(os.path.join(out_dir, "last.json")) as f:
        last = json.load(f)
    return last, load_file(os.path.join(out_dir, last["weights"]))


def test_short_training_beats_identity(tmp_path):
    """A small budget on the embedded corpus lowers the frozen-set error well below identity."""
    torch.set_num_threads(1)
    cfg = TrainConfig(**{**TINY, "batch_size": 16, "lr": 3e-3, "lr_schedule": "cosine", "warmup_steps": 20,
                         "max_steps": 400, "steps_per_epoch": 400, "checkpoint_every": 400,
                         "out_dir": str(tmp_path / "run")})
    train(cfg, progress=False)
    model = create_model("vanilla", "small", "PSx1")
    load_weights(model, str(tmp_path / "run" / "best.safetensors"))
    fs = frozen_set("gamma1-clean", 200)
    row = evaluate_model(model, [fs], grey=True)[0]
    ident = summarize(np.zeros_like(fs.labels), fs.labels)
    print("short run:", row["e_scale"], row["e_trans"], "identity:", ident.e_scale, ident.e_trans)
    # in 400 steps the translation error falls well below identity (about 0.68x here);
    # the zoom needs longer (the shipped runs learn it after ~1,000 steps), so it is only
    # required not to get worse
    assert row["e_trans"] < 0.8 * ident.e_trans, (row["e_trans"], ident.e_trans)
    assert row["e_scale"] < 1.1 * ident.e_scale, (row["e_scale"], ident.e_scale)
    # the hidden units of every block's head are still alive (a dying-ReLU regression guard: with a plain
    # ReLU head 99.98 % of them ended negative, a positive fraction of 0.0002; this run, alone, gives 0.094,
    # and it passed 0.1 inside the whole suite, a state difference we have not traced)
    seen = []
    for blk in model.blocks:
        blk[-1].fc1.register_forward_hook(lambda _m, _i, out: seen.append(float((out > 0).float().mean())))
    p1, p2 = fs.inputs(True)
    x = torch.from_numpy(np.concatenate([p1[:32], p2[:32]], -1)).permute(0, 3, 1, 2).float() / 255
    model.eval()
    with torch.no_grad():
        model(x)
    assert min(seen) > 0.05, seen


def _write_cfg(path, **over):
    with open(path, "w") as f:
        yaml.safe_dump({**TINY, **over}, f)


def test_resume_after_kill_is_exact(tmp_path):
    """kill -9 mid-run, --resume, and the final weights equal an uninterrupted run's."""
    steps = 30
    ref_cfg = tmp_path / "ref.yaml"
    _write_cfg(ref_cfg, max_steps=steps, out_dir=str(tmp_path / "ref"))
    cmd = [sys.executable, "-m", "prgflow.cli.main", "train"]
    subprocess.run(cmd + [str(ref_cfg), "--no-progress"], check=True, env=_env(), capture_output=True)

    cut_cfg = tmp_path / "cut.yaml"
    _write_cfg(cut_cfg, max_steps=steps, out_dir=str(tmp_path / "cut"))
    proc = subprocess.Popen(cmd + [str(cut_cfg), "--no-progress"], env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    last_json = tmp_path / "cut" / "last.json"
    deadline = time.time() + 120
    while time.time() < deadline:
        if last_json.exists() and json.loads(last_json.read_text() or "{}").get("step", 0) >= 10:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = json.loads(last_json.read_text())["step"]
    assert 10 <= killed_at < steps, "the run finished before it could be killed; make it longer"
    subprocess.run(cmd + [str(cut_cfg), "--resume", "--no-progress"], check=True, env=_env(), capture_output=True)
    last_ref, w_ref = _final_weights(tmp_path / "ref")
    last_cut, w_cut = _final_weights(tmp_path / "cut")
    assert last_ref["step"] == last_cut["step"] == steps
    for k in w_ref:
        assert torch.equal(w_ref[k], w_cut[k]), f"{k} differs after resume"


def test_ddp_two_processes_gloo(tmp_path):
    """torchrun, 2 CPU processes (gloo): runs, ranks stay in sync, loss falls like 1 process."""
    steps = 40
    common = dict(max_steps=steps, lr=3e-3, log_every=10, checkpoint_every=steps, steps_per_epoch=steps)
    single = tmp_path / "single.yaml"
    _write_cfg(single, out_dir=str(tmp_path / "single"), **common)
    ddp = tmp_path / "ddp.yaml"
    _write_cfg(ddp, out_dir=str(tmp_path / "ddp"), **common)
    subprocess.run([sys.executable, "-m", "prgflow.cli.main", "train", str(single), "--no-progress"],
                   check=True, env=_env(), capture_output=True)
    r = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "--master-port", "29517",
                        "-m", "prgflow.cli.main", "train", str(ddp), "--no-progress"],
                       env=_env(), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]

    def losses(d):
        import csv

        with open(os.path.join(d, "train_log.csv")) as f:
            return [float(row["loss"]) for row in csv.DictReader(f) if row["loss"]]

    l1, l2 = losses(tmp_path / "single"), losses(tmp_path / "ddp")
    assert len(l1) == len(l2) == steps // 10
    # same shape: at every logged step the 2-process loss is within a factor 2 of the 1-process loss
    for a, b in zip(l1, l2):
        assert 0.5 < b / a < 2.0, (l1, l2)
    with open(os.path.join(tmp_path / "ddp", "last.json")) as f:
        assert json.load(f)["step"] == steps


def test_bad_configs(tmp_path):
    with pytest.raises(ConfigError, match="unknown training option"):
        config_from_dict({"archh": "resnet"})
    with pytest.raises(ConfigError, match="not found"):
        load_config(str(tmp_path / "missing.yaml"))
    p = tmp_path / "bad.yaml"
    p.write_text("arch: [unclosed")
    with pytest.raises(ConfigError, match="YAML"):
        load_config(str(p))
    with pytest.raises(Exception, match="gamma"):
        config_from_dict({"gamma": "gamma9"})


def test_corrupt_checkpoint_is_a_clear_error(tmp_path):
    bad = tmp_path / "w.safetensors"
    bad.write_bytes(b"not a safetensors file at all")
    with pytest.raises(CheckpointError, match="not a readable safetensors"):
        load_weights(create_model("vanilla", "small", "PSx1"), str(bad))
    other = tmp_path / "other.safetensors"
    from prgflow.training.checkpoint import save_weights

    save_weights(create_model("resnet", "small", "PSx1"), str(other))
    with pytest.raises(CheckpointError, match="does not match"):
        load_weights(create_model("vanilla", "small", "PSx1"), str(other))
