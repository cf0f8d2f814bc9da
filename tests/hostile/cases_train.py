"""Hostile input for training, resuming, publishing and loading weights (ids ``train-``).

Training cases use a tiny run (VanillaNet small PSx1, batch 2, procedural images, a few steps):
a reference run of :data:`REF_STEPS` steps is trained once per session and copied into each
case's folder, so an "ok" case trains only the few steps it needs and every refusal is checked
against a real run folder (which must stay byte-identical).
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

from hostile.harness import Case

REF_STEPS = 8
TINY = dict(
    arch="vanilla", size="small", warps="PSx1", source="procedural:4", val_source="procedural:4", val_pairs=4,
    batch_size=2, lr=0.001, steps_per_epoch=4, max_steps=REF_STEPS, checkpoint_every=2, log_every=2,
    threads=1, tensorboard=False, seed=3, out_dir="run",
)


# --- setups -----------------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def _reference_run() -> str:
    """A finished run of TINY (checkpoints at steps 6 and 8), trained once per session."""
    from prgflow.training import TrainConfig, train

    root = tempfile.mkdtemp(prefix="prgflow-hostile-train-")
    train(TrainConfig(**{**TINY, "out_dir": os.path.join(root, "run")}), progress=False)
    return os.path.join(root, "run")


def _config(tmp: Path, name: str = "c.yaml", **over) -> None:
    (tmp / name).write_text(yaml.safe_dump({**TINY, **over}))


def _raw_config(text: str):
    def setup(tmp: Path) -> None:
        (tmp / "c.yaml").write_text(text)
    return setup


def _with_config(**over):
    return lambda tmp: _config(tmp, **over)


def _run_folder(tmp: Path, damage: dict[str, bytes | None] | None = None) -> None:
    """Config + a copy of the reference run in ``tmp/run``; ``damage``: file -> new bytes (None: delete)."""
    _config(tmp)
    shutil.copytree(_reference_run(), tmp / "run")
    for name, data in (damage or {}).items():
        if data is None:
            (tmp / "run" / name).unlink()
        else:
            (tmp / "run" / name).write_bytes(data)


def _damaged(**damage):
    def setup(tmp: Path) -> None:
        _run_folder(tmp, {k.replace("__", "."): v for k, v in damage.items()})
    return setup


def _truncated(name: str, keep: int = 100):
    def setup(tmp: Path) -> None:
        _run_folder(tmp)
        path = tmp / "run" / name
        path.write_bytes(path.read_bytes()[:keep])
    return setup


def _folder_with(*names: str):
    def setup(tmp: Path) -> None:
        _config(tmp)
        (tmp / "run").mkdir()
        for n in names:
            (tmp / "run" / n).write_text("mine\n")
    return setup


def _best_val_null(tmp: Path) -> None:
    """The reference run as if no validation had happened yet: best_val null (inf) in its records."""
    _run_folder(tmp)
    for name in ("last.json", f"ckpt-{REF_STEPS:08d}.json"):
        rec = json.loads((tmp / "run" / name).read_text())
        (tmp / "run" / name).write_text(json.dumps({**rec, "best_val": None, "best_step": -1}))


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _locked(pid_of):
    def setup(tmp: Path) -> None:
        _run_folder(tmp)
        (tmp / "run" / "train.lock").write_text(str(pid_of()))
    return setup


# --- checks -----------------------------------------------------------------------------


def _last(tmp: Path) -> dict:
    return json.loads((tmp / "run" / "last.json").read_text())


def _no_folder(name: str):
    def check(tmp: Path, _outcome) -> None:
        assert not (tmp / name).exists(), f"{name} was created by a refused command"
    return check


def _same_weights_as_reference(step: int):
    """Resumed from the older checkpoint and run on two steps past the reference's end: its checkpoint
    at ``step`` equals the uninterrupted reference run's, tensor for tensor."""
    def check(tmp: Path, _outcome) -> None:
        import torch
        from safetensors.torch import load_file

        last = _last(tmp)
        assert last["step"] == REF_STEPS + 2, last
        name = f"ckpt-{step:08d}.safetensors"
        ours, ref = load_file(str(tmp / "run" / name)), load_file(os.path.join(_reference_run(), name))
        assert ours.keys() == ref.keys() and all(torch.equal(ours[k], ref[k]) for k in ref)
        _log_is_consistent(tmp, _outcome)
    return check


def _log_is_consistent(tmp: Path, _outcome) -> None:
    """train_log.csv: one header, steps never go back, no step logged twice as a loss row."""
    lines = (tmp / "run" / "train_log.csv").read_text().splitlines()
    assert lines[0].startswith("step,") and not any(ln.startswith("step,") for ln in lines[1:])
    loss_steps = [int(ln.split(",")[0]) for ln in lines[1:] if ln.split(",")[2]]
    assert loss_steps == sorted(set(loss_steps)), loss_steps


def _appended(tmp: Path, _outcome) -> None:
    """Resumed past the reference's end: the old log is kept byte for byte and new rows follow it."""
    old = Path(_reference_run(), "train_log.csv").read_bytes()
    new = (tmp / "run" / "train_log.csv").read_bytes()
    assert new.startswith(old) and len(new) > len(old)
    assert _last(tmp)["step"] == REF_STEPS + 2


def _overwritten(tmp: Path, _outcome) -> None:
    """--overwrite: a new 4-step run; the old run's later checkpoints are gone, unrelated files stay."""
    run = tmp / "run"
    assert _last(tmp)["step"] == 4
    assert sorted(p.name for p in run.glob("ckpt-*.safetensors")) == ["ckpt-00000002.safetensors", "ckpt-00000004.safetensors"]
    assert (run / "notes.txt").read_text() == "mine\n"
    _log_is_consistent(tmp, _outcome)


def _lock_released(tmp: Path, outcome) -> None:
    assert not (tmp / "run" / "train.lock").exists()
    assert _last(tmp)["step"] == REF_STEPS + 2


def _steps_done(step: int):
    def check(tmp: Path, _outcome) -> None:
        assert _last(tmp)["step"] == step, _last(tmp)
    return check


def _said_finished(_tmp: Path, outcome) -> None:
    assert "already finished in run" in outcome.stdout, outcome.stdout


def _exponents_read(_tmp: Path, outcome) -> None:
    """PyYAML reads ``3e-4`` as a string; the config takes it as the number it spells."""
    assert (outcome.value.lr, outcome.value.max_steps) == (3e-4, 1000), outcome.value


def _best_val_is_a_number(tmp: Path, _outcome) -> None:
    """A best validation of null (strict JSON for inf: none yet) read back as inf, beaten by the next validation."""
    last = _last(tmp)
    assert last["step"] == REF_STEPS + 2 and isinstance(last["best_val"], float) and last["best_step"] == REF_STEPS + 2


def _fresh_run(tmp: Path, _outcome) -> None:
    assert _last(tmp)["step"] == 4 and not (tmp / "run" / "train.lock").exists()


# --- API callables ----------------------------------------------------------------------


def _load_into_vanilla(name: str):
    def run(tmp: Path):
        from prgflow.models import create_model
        from prgflow.training.checkpoint import load_weights

        load_weights(create_model("vanilla", "small", "PSx1"), str(tmp / name))
    return run


def _weights_file(data: bytes | None = None, arch: str = "vanilla", name: str = "w.safetensors"):
    """``tmp/name``: the given bytes, or real weights of ``arch`` small PSx1; a config.json of vanilla beside it."""
    def setup(tmp: Path) -> None:
        from prgflow.models import create_model
        from prgflow.training.checkpoint import save_weights

        if data is None:
            save_weights(create_model(arch, "small", "PSx1"), str(tmp / name))
        else:
            (tmp / name).write_bytes(data)
        (tmp / "config.json").write_text(json.dumps({"arch": "vanilla", "size": "small", "warps": "PSx1"}))
    return setup


def _model_folder(config_text: str):
    """``tmp/a``: real vanilla weights as best.safetensors and a config.json of ``config_text``."""
    def setup(tmp: Path) -> None:
        from prgflow.models import create_model
        from prgflow.training.checkpoint import save_weights

        (tmp / "a").mkdir()
        save_weights(create_model("vanilla", "small", "PSx1"), str(tmp / "a" / "best.safetensors"))
        (tmp / "a" / "config.json").write_text(config_text)
    return setup


def _truncated_weights(tmp: Path) -> None:
    _weights_file()(tmp)
    data = (tmp / "w.safetensors").read_bytes()
    (tmp / "w.safetensors").write_bytes(data[: len(data) // 2])


def _estimator(path: str):
    def run(tmp: Path):
        from prgflow.estimator import Estimator

        return Estimator.from_pretrained(str(tmp / path), device="cpu")
    return run


def _api(fn_name: str, *args):
    def run(tmp: Path):
        from prgflow.training import checkpoint

        return getattr(checkpoint, fn_name)(*[str(tmp / a) for a in args])
    return run


def _json_file(name: str, obj):
    def setup(tmp: Path) -> None:
        (tmp / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp / name).write_text(json.dumps(obj))
    return setup


def _train_api(resume: bool = False, overwrite: bool = False, **over):
    def run(tmp: Path):
        from prgflow.training import TrainConfig, train

        return train(TrainConfig(**{**TINY, "out_dir": str(tmp / "run"), **over}), resume=resume,
                     overwrite=overwrite, progress=False)
    return run


def _config_api(d):
    def run(_tmp: Path):
        from prgflow.training import config_from_dict

        return config_from_dict(d)
    return run


T = ("train", "c.yaml", "--no-progress")
R = T + ("--resume",)
R2 = R + ("--set", f"max_steps={REF_STEPS + 2}")  # resume and train two steps past the reference's end
P = ("publish", "run", "m", "--package-root", "pkg", "--docs-root", "docs", "--n", "4")
NO_PUBLISH = _no_folder("pkg")
RUN_FILES = ("run/*",)

CASES = [
    # 1. a used folder is never trained over: refused, byte-identical (the harness compares every file)
    Case("train-used-folder-longer-run", "cli", T + ("--set", "max_steps=4"), _run_folder, match=r"already holds a training run.*--resume.*--overwrite"),
    Case("train-used-folder-out-dir-option", "cli", T + ("--out-dir", "run"), _run_folder, match=r"out_dir run already holds"),
    Case("train-used-folder-api", "api", _train_api(max_steps=4), _run_folder, match="already holds a training run"),
    Case("train-folder-of-other-files", "cli", T, _folder_with("notes.txt"), match=r"not empty \(notes\.txt\)"),
    Case("train-out-dir-is-a-file", "cli", T + ("--out-dir", "c.yaml"), _with_config(), match=r"out_dir c\.yaml is a file"),
    Case("train-out-dir-empty-option", "cli", T + ("--out-dir", ""), _with_config(), match=r"--out-dir is empty"),
    Case("train-overwrite-clears-the-old-run", "cli", T + ("--overwrite", "--set", "max_steps=4"),
         lambda tmp: (_run_folder(tmp), (tmp / "run" / "notes.txt").write_text("mine\n")), expect="ok",
         check=_overwritten, may_change=("run/ckpt-*", "run/last.json", "run/config.json", "run/train_log.csv", "run/best.safetensors")),
    Case("train-resume-and-overwrite-exclude", "cli", R + ("--overwrite",), _run_folder, match="not allowed with"),
    Case("train-resume-and-overwrite-api", "api", _train_api(resume=True, overwrite=True), _run_folder, match="exclude each other"),
    # 2. the run lock
    Case("train-live-lock-refused", "cli", R2, _locked(os.getppid),
         match=r"being trained by process \d+"),
    Case("train-live-lock-refused-fresh", "cli", T, lambda tmp: (_config(tmp), (tmp / "run").mkdir(),
         (tmp / "run" / "train.lock").write_text(str(os.getppid()))), match="being trained by process"),
    Case("train-stale-lock-taken-over", "cli", R2, _locked(_dead_pid),
         expect="ok", check=_lock_released, may_change=RUN_FILES),
    # 4. --resume on a folder without a run; fallback past a damaged newest checkpoint
    Case("train-resume-missing-folder", "cli", R + ("--out-dir", "runz"), _with_config(), match=r"--resume: out_dir runz does not exist",
         check=_no_folder("runz")),
    Case("train-resume-empty-folder", "cli", R, _folder_with(), match=r"holds no training run \(it is empty\)"),
    Case("train-resume-folder-of-other-files", "cli", R, _folder_with("a.png", "b.png"), match=r"holds no training run \(it holds only a\.png, b\.png\)"),
    Case("train-resume-truncated-optim-falls-back", "cli", R2, _truncated("ckpt-00000008.optim.pt"),
         expect="ok", check=_same_weights_as_reference(REF_STEPS), may_change=RUN_FILES),
    Case("train-resume-garbage-weights-falls-back", "cli", R2, _damaged(**{"ckpt-00000008__safetensors": b"garbage" * 50}),
         expect="ok", check=_same_weights_as_reference(REF_STEPS), may_change=RUN_FILES),
    Case("train-resume-empty-weights-falls-back", "cli", R2, _damaged(**{"ckpt-00000008__safetensors": b""}),
         expect="ok", check=_same_weights_as_reference(REF_STEPS), may_change=RUN_FILES),
    Case("train-resume-missing-optim-falls-back", "cli", R2, _damaged(**{"ckpt-00000008__optim__pt": None}),
         expect="ok", check=_same_weights_as_reference(REF_STEPS), may_change=RUN_FILES),
    Case("train-resume-garbage-last-json", "cli", R2, _damaged(**{"last__json": b"{not json"}),
         expect="ok", check=_steps_done(REF_STEPS + 2), may_change=RUN_FILES),
    Case("train-resume-nothing-intact", "cli", R2, _damaged(**{"ckpt-00000008__safetensors": b"x", "ckpt-00000006__optim__pt": b"y"}),
         match=r"no intact checkpoint to resume in run"),
    # 5. the log is appended on resume (never rewritten in place); last.json is strict JSON
    Case("train-resume-appends-the-log", "cli", R2, _run_folder,
         expect="ok", check=_appended, may_change=RUN_FILES),
    Case("train-resume-finished-run-skipped", "cli", R, _run_folder, expect="ok", check=_said_finished),
    Case("train-resume-best-val-null", "cli", R2, _best_val_null, expect="ok",
         check=_best_val_is_a_number, may_change=RUN_FILES),
    # 6. config values, checked before any work (no run folder is created)
    *[Case(f"train-config-{cid}", "cli", T, _with_config(**{key: value}), match=pattern, check=_no_folder("run"))
      for cid, key, value, pattern in [
          ("lr-word", "lr", "fast", r"lr: 'fast' is not a number"),
          ("batch-size-word", "batch_size", "thirty-two", r"batch_size: 'thirty-two' is not a whole number"),
          ("lr-negative", "lr", -0.001, r"lr: -0\.001 is out of range; give a positive learning rate"),
          ("lr-zero", "lr", 0, r"lr: 0 is out of range"),
          ("lr-nan", "lr", float("nan"), r"lr: nan is not a finite number"),
          ("checkpoint-every-zero", "checkpoint_every", 0, r"checkpoint_every: 0 is out of range"),
          ("max-steps-negative", "max_steps", -5, r"max_steps: -5 is out of range"),
          ("max-steps-zero", "max_steps", 0, r"max_steps: 0 is out of range.*leave max_steps out"),
          ("batch-size-zero", "batch_size", 0, r"batch_size: 0 is out of range"),
          ("batch-size-negative", "batch_size", -3, r"batch_size: -3 is out of range"),
          ("batch-size-fraction", "batch_size", 2.5, r"batch_size: 2\.5 is not a whole number"),
          ("log-every-zero", "log_every", 0, r"log_every: 0 is out of range"),
          ("steps-per-epoch-zero", "steps_per_epoch", 0, r"steps_per_epoch: 0 is out of range"),
          ("val-pairs-zero", "val_pairs", 0, r"val_pairs: 0 is out of range"),
          ("seed-negative", "seed", -1, r"seed: -1 is out of range"),
          ("grey-word", "grey", "yes please", r"grey: 'yes please' is not true or false"),
          ("ema-decay-one", "ema_decay", 1.0, r"ema_decay: 1\.0 is out of range"),
          ("gamma-unknown", "gamma", "gamma9", r"gamma: unknown gamma 'gamma9'"),
          ("arch-unknown", "arch", "resnett", r"arch: 'resnett' is unknown"),
          ("size-unknown", "size", "medium", r"size: .*'medium'"),
          ("warps-bad", "warps", "Q9", r"warps: cannot parse warp configuration 'Q9'"),
          ("resolution-bad", "resolution", 77, r"resolution: .*77"),
          ("schedule-unknown", "lr_schedule", "linear", r"lr_schedule: 'linear'"),
          ("weights-negative", "component_loss_weights", [1, -1, 1], r"component_loss_weights: \[1, -1, 1\] is out of range"),
          ("unknown-key", "lrr", 0.1, r"unknown training option 'lrr'; did you mean 'lr'"),
          ("lr-above-one", "lr", 5, r"lr: 5 is out of range; give a positive learning rate up to 1"),
          ("lr-overflows-float32", "lr", 1e300, r"lr: 1e\+300 is out of range"),
          ("weight-decay-huge", "weight_decay", 1e300, r"weight_decay: 1e\+300 is out of range"),
          ("da-strength-huge", "da_strength", 1e300, r"da_strength: 1e\+300 is out of range"),
          ("gamma-zoom-folds", "gamma", [1.0, 0.2, 0.2], r"gamma: gamma \[1\.0, 0\.2, 0\.2\] is out of range: s must be < 1"),
          ("gamma-shift-leaves-crop", "gamma", [0.2, 3.0, 0.2], r"gamma: .* is out of range.*tx, ty <= 1"),
          ("source-procedural-negative", "source", "procedural:-3", r"'procedural:-3': N must be a positive whole number"),
          ("source-procedural-word", "source", "procedural:many", r"'procedural:many': N must be a positive whole number"),
          ("unknown-key-far", "zzz_option", 1, r"unknown training option 'zzz_option'; known options: arch"),
      ]],
    Case("train-config-lr-exponent-is-a-number", "api", _config_api({"lr": "3e-4", "max_steps": "1e3"}), expect="ok",
         check=_exponents_read),
    Case("train-config-not-a-mapping-api", "api", _config_api([1, 2]), match="must be a mapping"),
    Case("train-config-built-in-code-checked", "api", _train_api(batch_size=0), match=r"batch_size: 0 is out of range",
         check=_no_folder("run")),
    Case("train-config-missing", "cli", ("train", "nope.yaml"), match=r"training config not found: nope\.yaml"),
    Case("train-config-is-folder", "cli", ("train", "."), match=r"training config \. is a folder"),
    Case("train-config-not-yaml", "cli", T, _raw_config("arch: [unclosed\n"), match=r"c\.yaml is not valid YAML"),
    Case("train-config-a-list", "cli", T, _raw_config("- 1\n- 2\n"), match=r"c\.yaml must hold a mapping.*not a YAML list"),
    Case("train-config-a-scalar", "cli", T, _raw_config("just words\n"), match=r"must hold a mapping.*str"),
    Case("train-config-empty", "cli", T, _raw_config(""), match=r"c\.yaml holds no options"),
    Case("train-config-binary", "cli", T, lambda tmp: (tmp / "c.yaml").write_bytes(bytes(range(256)) * 4),
         match=r"c\.yaml"),
    Case("train-config-stages-not-list", "cli", T, _with_config(stages="more"), match=r"'stages' must be a list"),
    Case("train-config-stage-bad-value", "cli", T, _with_config(stages=[{"lr": "fast"}]), match=r"stage 2: training option lr: 'fast'"),
    Case("train-config-stage-sets-out-dir", "cli", T, _with_config(stages=[{"out_dir": "x"}]), match=r"stage 2 sets \['out_dir'\]"),
    Case("train-set-bad-value", "cli", T + ("--set", "lr=fast"), _with_config(), match=r"--set: training option lr: 'fast'",
         check=_no_folder("run")),
    Case("train-set-no-equals", "cli", T + ("--set", "lr"), _with_config(), match=r"--set needs KEY=VALUE"),
    Case("train-set-unknown-key", "cli", T + ("--set", "bach_size=4"), _with_config(), match=r"'bach_size'; did you mean 'batch_size'"),
    Case("train-stages-out-of-range", "cli", T + ("--stages", "3"), _with_config(), match=r"--stages must be between 1 and 1"),
    Case("train-init-from-missing", "cli", T, _with_config(init_from="nope.safetensors"), match=r"init_from: weights file not found: nope",
         check=_no_folder("run")),
    Case("train-init-from-garbage", "cli", T, lambda tmp: (_config(tmp, init_from="w.safetensors"),
         (tmp / "w.safetensors").write_bytes(b"\x00" * 64)), match=r"init_from: w\.safetensors is not a readable safetensors",
         check=_no_folder("run")),
    Case("train-source-unknown", "cli", T, _with_config(source="nonsense"), match=r"unknown image source 'nonsense'",
         check=_no_folder("run")),
    Case("train-val-source-missing-folder", "cli", T, _with_config(val_source="folder:nowhere"), match=r"image folder not found: nowhere",
         check=_no_folder("run")),
    Case("train-loss-unknown", "cli", T, _with_config(loss="bogus"), match=r"bad loss shorthand 'bogus'", check=_no_folder("run")),
    Case("train-extra-input-unknown", "cli", T, _with_config(extra={"input": "X"}), match=r"extra\.input: 'X'"),
    Case("train-fresh-in-new-folder-ok", "cli", T + ("--set", "max_steps=4"), _with_config(), expect="ok", check=_fresh_run),
    # 7. weights for inference: each damage a CheckpointError naming the file
    Case("train-weights-empty", "api", _load_into_vanilla("w.safetensors"), _weights_file(b""), match=r"w\.safetensors is empty"),
    Case("train-weights-garbage", "api", _load_into_vanilla("w.safetensors"), _weights_file(b"not a safetensors file"),
         match=r"w\.safetensors is not a readable safetensors file"),
    Case("train-weights-huge-header", "api", _load_into_vanilla("w.safetensors"), _weights_file(b"\xff" * 8 + b"{}"),
         match=r"w\.safetensors is not a readable"),
    Case("train-weights-truncated", "api", _load_into_vanilla("w.safetensors"), _truncated_weights,
         match=r"w\.safetensors is not a readable safetensors file"),
    Case("train-weights-other-architecture", "api", _load_into_vanilla("w.safetensors"), _weights_file(arch="resnet"),
         match=r"w\.safetensors does not match this model"),
    Case("train-weights-missing", "api", _load_into_vanilla("nope.safetensors"), match=r"weights file not found: .*nope\.safetensors"),
    Case("train-weights-a-folder", "api", _load_into_vanilla("."), match=r"is a folder, not a weights file"),
    Case("train-estimator-truncated-file", "api", _estimator("w.safetensors"), _truncated_weights, match=r"w\.safetensors is not a readable"),
    Case("train-estimator-other-architecture", "api", _estimator("w.safetensors"), _weights_file(arch="resnet"),
         match=r"w\.safetensors does not match this model"),
    Case("train-estimator-run-with-garbage-best", "api", _estimator("run"), _damaged(best__safetensors=b"garbage"),
         match=r"run/best\.safetensors is not a readable"),
    Case("train-estimator-config-a-list", "api", _estimator("a"), _model_folder("[1, 2]"), match=r"a/config\.json.*list"),
    Case("train-estimator-config-lacks-arch", "api", _estimator("a"), _model_folder('{"size": "small", "warps": "PSx1"}'),
         match=r"a/config\.json lacks 'arch'"),
    Case("train-estimator-last-json-without-weights", "api", _estimator("b"), lambda tmp: (_json_file("b/last.json", {"step": 3})(tmp),
         _json_file("b/config.json", {"arch": "vanilla", "size": "small", "warps": "PSx1"})(tmp)), match=r"b/last\.json lacks 'weights'"),
    Case("train-model-config-a-list", "api", _api("read_model_config", "config.json"), _json_file("config.json", [1, 2]),
         match=r"config\.json holds a JSON list, not an object"),
    Case("train-model-config-lacks-arch", "api", _api("read_model_config", "config.json"),
         _json_file("config.json", {"size": "small", "warps": "PSx1"}), match=r"config\.json lacks 'arch'"),
    Case("train-model-config-arch-not-a-name", "api", _api("read_model_config", "config.json"),
         _json_file("config.json", {"arch": 3, "size": "small", "warps": "PSx1"}), match=r"config\.json: arch is 3"),
    Case("train-last-json-without-weights", "api", _api("last_weights", "run"), _json_file("run/last.json", {"step": 3}),
         match=r"run/last\.json lacks 'weights'"),
    Case("train-last-json-weights-outside", "api", _api("last_weights", "run"), _json_file("run/last.json", {"weights": "../x"}),
         match=r"names no weights file"),
    # publish: every problem found before the evaluation, nothing written
    Case("train-publish-missing-run", "cli", P, match=r"run folder run not found", check=NO_PUBLISH),
    Case("train-publish-no-best", "cli", P, _damaged(best__safetensors=None), match=r"run has no best\.safetensors", check=NO_PUBLISH),
    Case("train-publish-config-a-list", "cli", P, _damaged(config__json=b"[1, 2]"), match=r"run/config\.json holds a JSON list",
         check=NO_PUBLISH),
    Case("train-publish-config-lacks-arch", "cli", P, _damaged(config__json=b'{"size": "small", "warps": "PSx1"}'),
         match=r"run/config\.json lacks 'arch'", check=NO_PUBLISH),
    Case("train-publish-last-json-lacks-step", "cli", P, _damaged(last__json=b"{}"), match=r"run/last\.json lacks 'step'",
         check=NO_PUBLISH),
    Case("train-publish-last-json-garbage", "cli", P, _damaged(last__json=b"\x00\x01"), match=r"run/last\.json is unreadable or corrupt",
         check=NO_PUBLISH),
    Case("train-publish-garbage-best", "cli", P, _damaged(best__safetensors=b"x" * 40), match=r"run/best\.safetensors is not a readable",
         check=NO_PUBLISH),
    Case("train-publish-bad-name", "cli", ("publish", "run", "../evil", "--package-root", "pkg", "--docs-root", "docs"), _run_folder,
         match=r"model name '\.\./evil' is not a plain name", check=NO_PUBLISH),
    Case("train-publish-n-zero", "cli", P[:-1] + ("0",), _run_folder, match=r"--n 0", check=NO_PUBLISH),
    Case("train-publish-package-root-is-file", "cli", ("publish", "run", "m", "--package-root", "c.yaml", "--docs-root", "docs"),
         _run_folder, match=r"--package-root .*c\.yaml.* is a file", check=_no_folder("docs")),
]
