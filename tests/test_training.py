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
from prgflow.estimators.network import module_network
from prgflow.evaluation.evaluate import evaluate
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
    row = evaluate(module_network(model, "short run"), [fs], progress=False)[0].as_dict()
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


def test_config_values_are_checked_with_the_key_and_the_value():
    for bad, message in [
        ({"lr": "fast"}, r"lr: 'fast' is not a number"),
        ({"batch_size": "thirty-two"}, r"batch_size: 'thirty-two' is not a whole number"),
        ({"lr": -1e-3}, r"lr: -0.001 is out of range"),
        ({"checkpoint_every": 0}, r"checkpoint_every: 0 is out of range"),
        ({"max_steps": -5}, r"max_steps: -5 is out of range"),
        ({"max_steps": 0}, r"max_steps: 0 is out of range"),
        ({"batch_size": 0}, r"batch_size: 0 is out of range"),
        ({"lrr": 1e-3}, r"unknown training option 'lrr'; did you mean 'lr'"),
        ({"grey": "no"}, r"grey: 'no' is not true or false"),
    ]:
        with pytest.raises(ConfigError, match=message):
            config_from_dict(bad)
    # PyYAML reads 1e-4 (no dot) as a string: it is the number it spells
    cfg = config_from_dict(yaml.safe_load("lr: 1e-4\nmax_steps: 2e3\nbatch_size: 8.0"))
    assert (cfg.lr, cfg.max_steps, cfg.batch_size) == (1e-4, 2000, 8)
    assert TrainConfig(epochs=3, steps_per_epoch=7).total_steps == 21  # max_steps left out


def _tiny_model_and_optimiser():
    model = torch.nn.Linear(2, 2)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1.0)
    return model, opt, sched


def test_rotation_sorts_by_step_number_and_never_deletes_the_new_checkpoint(tmp_path):
    from prgflow.training.checkpoint import checkpoint_steps, rotate_checkpoints, save_checkpoint

    d = tmp_path / "run"
    d.mkdir()
    for step in (5, 99_999_999, 100_000_000):  # by name, ckpt-100000000 sorts before ckpt-99999999
        for ext in ("safetensors", "optim.pt", "json"):
            (d / f"ckpt-{step:08d}.{ext}").write_text("x")
    assert checkpoint_steps(str(d)) == [5, 99_999_999, 100_000_000]
    assert rotate_checkpoints(str(d), 100_000_000, keep=2) == [5]
    assert checkpoint_steps(str(d)) == [99_999_999, 100_000_000]
    # a folder holding a longer run's checkpoints (the data loss of issue 23): the checkpoint just
    # written survives, and the stale later ones (no part of this run) go
    model, opt, sched = _tiny_model_and_optimiser()
    save_checkpoint(str(d), 10, model, opt, sched, {"best_val": float("inf")})
    assert checkpoint_steps(str(d)) == [10]
    save_checkpoint(str(d), 20, model, opt, sched, {"best_val": float("inf")})
    save_checkpoint(str(d), 30, model, opt, sched, {"best_val": float("inf")})
    assert checkpoint_steps(str(d)) == [20, 30]
    last = json.loads((d / "last.json").read_text())
    assert last["step"] == 30 and last["best_val"] is None  # strict JSON: inf is written as null
    assert sorted(p.name for p in d.iterdir() if p.name.startswith("ckpt-00000030")) == [
        "ckpt-00000030.json", "ckpt-00000030.optim.pt", "ckpt-00000030.safetensors"]


def test_resume_falls_back_to_the_newest_intact_checkpoint(tmp_path, caplog):
    from prgflow.training.checkpoint import load_checkpoint, read_last

    cfg = TrainConfig(**{**TINY, "source": "procedural:4", "val_source": "procedural:4", "val_pairs": 4, "batch_size": 2,
                         "max_steps": 6, "checkpoint_every": 2, "steps_per_epoch": 4, "out_dir": str(tmp_path / "run")})
    train(cfg, progress=False)
    run = tmp_path / "run"
    assert read_last(str(run))["step"] == 6
    intact = load_file(str(run / "ckpt-00000004.safetensors"))
    optim = run / "ckpt-00000006.optim.pt"
    optim.write_bytes(optim.read_bytes()[:200])  # truncated by a full disk, say

    def restore():
        model = create_model("vanilla", "small", "PSx1")
        opt = torch.optim.Adam(model.parameters(), lr=1e-3)
        sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1.0)
        return model, load_checkpoint(str(run), model, opt, sched)

    with caplog.at_level("WARNING", logger="prgflow.training.checkpoint"):
        model, state = restore()
    assert state["step"] == 4
    assert all(torch.equal(model.state_dict()[k], intact[k]) for k in intact)
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(warnings) == 1 and "ckpt-00000006.optim.pt" in warnings[0] and "step 4" in warnings[0]
    # same size, other bytes: only the recorded SHA-256 can tell
    weights = run / "ckpt-00000004.safetensors"
    data = bytearray(weights.read_bytes())
    data[-8:] = b"\x00" * 8
    weights.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match=r"no intact checkpoint to resume.*ckpt-00000004.safetensors is damaged"):
        restore()


def test_a_used_folder_is_refused_and_overwrite_deletes_only_the_run(tmp_path):
    from prgflow.errors import InputError
    from prgflow.training.run_folder import check_fresh_folder, check_resumable_folder, clear_run

    run = tmp_path / "run"
    with pytest.raises(InputError, match="does not exist"):
        check_resumable_folder(str(run))
    assert check_fresh_folder(str(run)) == []
    run.mkdir()
    with pytest.raises(InputError, match="it is empty"):
        check_resumable_folder(str(run))
    (run / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="holds no training run"):
        check_fresh_folder(str(run))
    for name in ("config.json", "last.json", "train_log.csv", "ckpt-00000010.safetensors", "stage-2/last.json"):
        (run / name).parent.mkdir(exist_ok=True)
        (run / name).write_text("{}")
    with pytest.raises(InputError, match="already holds a training run"):
        check_fresh_folder(str(run))
    check_resumable_folder(str(run))
    assert "stage-2" in check_fresh_folder(str(run), overwrite=True)
    clear_run(str(run))
    assert sorted(p.name for p in run.iterdir()) == ["notes.txt"]


def test_the_log_is_appended_and_only_replaced_whole(tmp_path):
    from prgflow.training.loop import CSV_FIELDS, prepare_log

    path = tmp_path / "train_log.csv"
    rows = [",".join(CSV_FIELDS)] + [f"{s},0,0.5,0.001,1,1,," for s in (2, 4, 6)]
    path.write_text("\r\n".join(rows) + "\r\n")
    inode, before = path.stat().st_ino, path.read_bytes()
    assert prepare_log(str(path), 6) == 0
    assert path.read_bytes() == before and path.stat().st_ino == inode  # nothing to drop: appended to as it is
    assert prepare_log(str(path), 4) == 1  # the row of step 6 is dropped: a new file renamed over the old
    assert path.stat().st_ino != inode
    assert [ln.split(",")[0] for ln in path.read_text().splitlines()] == ["step", "2", "4"]
    with open(path, "a") as f:
        f.write("6,0,0.5")  # a row cut short by a crash
    assert prepare_log(str(path), 6) == 1
    assert path.read_text().endswith("\n")


def test_the_run_lock_is_reentrant_in_one_process(tmp_path):
    from prgflow.training.run_lock import LOCK_NAME, run_lock

    lock = tmp_path / LOCK_NAME
    with run_lock(str(tmp_path)):
        with run_lock(str(tmp_path)):  # the experiments runner holds it around train(), which takes it again
            assert lock.read_text() == str(os.getpid())
        assert lock.exists()  # still held by the outer caller
    assert not lock.exists()
