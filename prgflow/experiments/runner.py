"""Train what a table needs (cached by config hash, resumable), evaluate, fill the cells.

Runs live in ``runs_dir/<hash>/`` where the hash covers the :class:`RunSpec`
and the training part of the :class:`Budget`; a run whose ``done.json`` exists
is reused, an unfinished one is resumed (``prgflow.training.train(resume=True)``).
Evaluations are cached beside it (``eval-<set>-n<N>-<input>.json``), so a table
that shares runs with another (VanillaNet4 Tx2,Sx2 appears in four) costs
nothing the second time.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import os
import time
from dataclasses import dataclass

import numpy as np
import torch

from prgflow.data.frozen import FrozenSet, frozen_set
from prgflow.errors import ConfigError
from prgflow.estimators.network import module_network
from prgflow.evaluation.evaluate import evaluate
from prgflow.experiments.run_lock import run_lock
from prgflow.experiments.spec import Column, Row, RunSpec, TableSpec
from prgflow.io_utils import write_json_atomic
from prgflow.losses.transforms import high_pass
from prgflow.metrics import summarize

log = logging.getLogger(__name__)


class NotRun(Exception):
    """A run (or classical evaluation) that is not done, asked for with ``train=False``."""


@dataclass(frozen=True)
class Budget:
    """How much this machine spends per run: training steps, batch, evaluation pairs."""

    steps: int = 200
    batch_size: int = 8
    lr: float = 1e-4  # the paper's
    source: str = "embedded:train+procedural"
    seed: int = 0
    eval_pairs: int = 200
    eval_source: str = "embedded:test"
    threads: int = 1
    schedule: str = "cosine"  # learning-rate schedule (prgflow.training.schedule), warm-up of warmup_steps
    detach_warps: bool = False  # stop each block's gradient at its input warp (TrainConfig.detach_warps)

    @property
    def warmup_steps(self) -> int:
        """Linear warm-up: a tenth of the run, at most 300 steps."""
        return min(300, self.steps // 10)

    def training(self) -> dict:
        """The fields that change what a run learns (part of the run hash)."""
        fields = {"steps": self.steps, "batch_size": self.batch_size, "lr": self.lr, "source": self.source, "seed": self.seed,
                  "schedule": self.schedule}
        if self.detach_warps:  # only when set: the runs made before the option keep their hashes
            fields["detach_warps"] = True
        return fields

    def describe(self) -> str:
        return (f"{self.steps} steps x batch {self.batch_size} (= {self.steps * self.batch_size} pairs), Adam lr {self.lr:g} "
                f"({self.schedule} schedule, {self.warmup_steps} warm-up steps"
                + (", gradients stopped at each block's input warp), " if self.detach_warps else "), ") +
                f"train source `{self.source}`; evaluation on {self.eval_pairs} pairs per frozen set from `{self.eval_source}`")


def _read_json(path: str) -> dict | None:
    if not os.path.isfile(path):
        return None
    with open(path, encoding="utf-8") as f:
        return json.load(f)


class Runner:
    def __init__(self, budget: Budget, runs_dir: str, train: bool = True) -> None:
        if budget.steps < 1 or budget.batch_size < 1 or budget.eval_pairs < 1:
            raise ConfigError(f"budget steps, batch size and evaluation pairs must be >= 1, got {budget}")
        self.budget = budget
        self.runs_dir = runs_dir
        self.train = train  # False: only runs already done count; the others' cells read "-" (not run)
        torch.set_num_threads(budget.threads)

    # --- training ---------------------------------------------------------------

    def run_dir(self, spec: RunSpec) -> str:
        return os.path.join(self.runs_dir, spec.key(self.budget.training()))

    def ensure_trained(self, spec: RunSpec) -> str:
        out = self.run_dir(spec)
        if _read_json(os.path.join(out, "done.json")):
            return out
        if not self.train:
            raise NotRun(spec.describe())
        if spec.teacher is not None and spec.method == "distill":
            self.ensure_trained(spec.teacher)
        with run_lock(out):
            if _read_json(os.path.join(out, "done.json")):  # finished by another process while we waited
                return out
            write_json_atomic(os.path.join(out, "spec.json"), {"spec": spec.as_dict(), "budget": self.budget.training()})
            log.info("training %s -> %s", spec.describe(), out)
            t0 = time.time()
            state = self._train(spec, out)
            if state.get("finished"):
                write_json_atomic(os.path.join(out, "done.json"), {"state": state, "seconds": time.time() - t0})
        if not state.get("finished"):
            raise ConfigError(f"run {out} stopped before its budget; rerun the same command to resume it")
        return out

    def _train(self, spec: RunSpec, out: str) -> dict:
        if spec.method == "projection":
            from prgflow.experiments.joint import train_projection

            return train_projection(spec, self.budget, out)
        from prgflow.training import train

        return train(self.train_config(spec, out), resume=True, progress=False)

    def train_config(self, spec: RunSpec, out_dir: str):
        from prgflow.training import TrainConfig

        b = self.budget
        extra: dict = {"input": spec.input}
        if spec.self_supervised:
            extra["self_supervised"] = dict(spec.self_supervised)
        loss = spec.loss
        if spec.method == "distill":
            t = spec.teacher
            extra["teacher"] = {"arch": t.arch, "size": t.size, "warps": t.warps, "grey": t.grey, "weights": self.weights_path(t)}
            loss = "distill"
        return TrainConfig(
            arch=spec.arch, size=spec.size, warps=spec.warps, grey=spec.grey, source=b.source, gamma=spec.gamma,
            da_strength=1.0 if spec.da else 0.0, batch_size=b.batch_size, lr=b.lr, loss=loss,
            lr_schedule=b.schedule, warmup_steps=b.warmup_steps,
            steps_per_epoch=b.steps, epochs=1, max_steps=b.steps, checkpoint_every=max(b.steps // 4, 25),
            log_every=max(b.steps // 10, 1), seed=b.seed, out_dir=out_dir, threads=b.threads,
            tensorboard=False, val_pairs=min(64, b.eval_pairs), extra=extra, detach_warps=b.detach_warps,
        )

    def weights_path(self, spec: RunSpec) -> str:
        out = self.ensure_trained(spec)
        with open(os.path.join(out, "last.json"), encoding="utf-8") as f:
            return os.path.join(out, json.load(f)["weights"])

    def load_model(self, spec: RunSpec) -> torch.nn.Module:
        from prgflow.models import create_model
        from prgflow.training.checkpoint import load_weights

        model = create_model(spec.arch, spec.size, spec.warps, 1 if spec.grey else 3)
        load_weights(model, self.weights_path(spec))
        return model.eval()

    # --- evaluation ---------------------------------------------------------------

    def frozen(self, name: str) -> FrozenSet:
        return frozen_set(name, self.budget.eval_pairs, self.budget.eval_source)

    def evaluate(self, spec: RunSpec, set_name: str, test_input: str = "") -> dict:
        """Summary (medians, means, p90, failure rate, ms per pair) of ``spec`` on one frozen set."""
        test_input = test_input or spec.input
        path = os.path.join(self.run_dir(spec), f"eval-{set_name}-n{self.budget.eval_pairs}-{test_input}.json")
        cached = _read_json(path)
        if cached:
            return cached
        from prgflow.models import count_flops, count_params

        model = self.load_model(spec)
        in_ch = 1 if spec.grey else 3
        fs = represent(self.frozen(set_name), test_input, in_ch)
        row = evaluate(module_network(model, spec.describe()), [fs], progress=False)[0].as_dict()
        row["params_m"] = count_params(model) / 1e6
        row["flops_g"] = count_flops(model, in_ch) / 1e9
        row["test_input"] = test_input
        write_json_atomic(path, row)
        return row

    def identity(self, set_name: str) -> dict:
        fs = self.frozen(set_name)
        return summarize(np.zeros_like(fs.labels), fs.labels).as_dict()

    def classical(self, method: str) -> dict[str, dict]:
        """``{set name: row}`` of one classical baseline (``prgflow bench classical``), cached."""
        path = os.path.join(self.runs_dir, f"classical-{method}-n{self.budget.eval_pairs}.json")
        cached = _read_json(path)
        if cached:
            return cached
        if not self.train:
            raise NotRun(f"classical {method}")
        from prgflow.evaluation.classical import ClassicalBenchConfig, run_classical

        rows = run_classical(ClassicalBenchConfig(methods=(method,), gammas=("gamma1",), n=self.budget.eval_pairs, source=self.budget.eval_source))
        out = {f"{r.gamma}-{'da' if r.da else 'clean'}": r.as_dict() for r in rows}
        write_json_atomic(path, out)
        return out

    # --- a table ------------------------------------------------------------------

    def cell(self, row: Row, col: Column) -> dict | None:
        """The summary behind one cell (``None``: not reproduced)."""
        if row.test_input == "-":
            return None
        set_name = f"{col.gamma or 'gamma1'}-{'da' if (col.da or row.test_da) else 'clean'}"
        if row.test_input.startswith("classical:"):
            return self.classical(row.test_input.split(":", 1)[1])[set_name]
        run = row.run_da if col.da else row.run
        if run is None:
            return self.identity(set_name) if col.gamma else None
        return self.evaluate(run, set_name, row.test_input)

    def _done(self, spec: RunSpec) -> bool:
        return os.path.isfile(os.path.join(self.run_dir(spec), "done.json"))

    def training_losses(self, spec: RunSpec) -> tuple[float, float] | None:
        """(first, last) logged training loss of a run: did the loss go down?"""
        out = self.run_dir(spec)
        log_path = os.path.join(out, "train_log.csv")
        if os.path.isfile(log_path):
            with open(log_path, encoding="utf-8") as f:
                vals = [float(r["loss"]) for r in csv.DictReader(f) if r.get("loss")]
            return (vals[0], vals[-1]) if vals else None
        last = _read_json(os.path.join(out, "last.json")) or {}
        return (last["first_loss"], last["last_loss"]) if last.get("first_loss") is not None else None

    def run_table(self, table: TableSpec) -> list[dict]:
        """One dict per row: ``label``, ``ours`` ``{col key: value}``, ``paper``, ``fail`` ``{set label: rate}``."""
        for spec in table.runs() if self.train else ():
            self.ensure_trained(spec)
        out = []
        for row in table.rows:
            ours, fail = {}, {}
            for col in table.columns:
                try:
                    summ = self.cell(row, col)
                except NotRun:
                    summ = None
                ours[col.key] = None if summ is None else summ.get(col.metric)
                if summ is not None and col.gamma:
                    fail[col.set_label] = summ.get("failure_rate")
            losses = None if row.run is None or row.test_input == "-" or not self._done(row.run) else self.training_losses(row.run)
            out.append({"label": row.label, "ours": ours, "paper": dict(row.paper), "fail": fail, "train_loss": losses})
        return out


def represent(fs: FrozenSet, test_input: str, in_channels: int) -> FrozenSet:
    """The frozen set's patches as the network sees them (``I``, ``G``, ``Z(I)``, ``Z(G)``), uint8.

    A grey input for a 3-channel network is the grey image in all three
    channels; ``Z`` is coded as ``255 (0.5 + Z(x / 255))``, the training
    representation of :func:`prgflow.losses.transforms.network_input`.
    """
    if test_input not in ("I", "G", "Z(I)", "Z(G)"):
        raise ConfigError(f"unknown test input {test_input!r}; use I, G, Z(I) or Z(G)")
    use_grey = in_channels == 1 or test_input in ("G", "Z(G)")
    p1, p2 = fs.inputs(grey=use_grey)
    if test_input.startswith("Z"):
        p1, p2 = _high_pass_u8(p1), _high_pass_u8(p2)
    if p1.shape[-1] != in_channels:
        p1, p2 = np.repeat(p1, in_channels, axis=-1), np.repeat(p2, in_channels, axis=-1)
    return dataclasses.replace(fs, p1=p1, p2=p2)


def _high_pass_u8(p: np.ndarray) -> np.ndarray:
    x = torch.from_numpy(np.array(p, copy=True)).permute(0, 3, 1, 2).float() / 255.0  # frozen sets are read-only
    z = (0.5 + high_pass(x)).clamp(0, 1).mul(255).round().to(torch.uint8)
    return z.permute(0, 2, 3, 1).numpy()
