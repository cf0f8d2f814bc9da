"""The one evaluation: any pair estimator on frozen sets -> one row per set, errors and timing.

    >>> rows = evaluate("resnet4-t2s2-large", ["gamma1-clean"], n=100)
    >>> rows[0].e_scale, rows[0].ms_per_pair          # paper px (median), CPU ms per pair

Behind ``prgflow eval``, ``bench classical`` (:mod:`prgflow.evaluation.classical`), ``bench robustness``
(:func:`predict`, through :mod:`prgflow.evaluation.robustness`), the runtime accuracy checks of
``export`` and ``bench accuracy`` (:mod:`prgflow.evaluation.runtime_accuracy`), ``experiments``, ``publish``
and training's validation.  Errors are :func:`prgflow.metrics.summarize` of the predictions (NaN rows =
no estimate = failure).

What each kind of estimator is fed, and how a batch is run, are rules of this module, one per kind
(:data:`INPUTS`, :data:`BATCH_RUNS`), kept exactly as the loops it replaced did, so the published numbers
stay what they were:

* ``network``, ``runtime``: ``fs.inputs(grey=card.grey)``, luma rounded to uint8 by OpenCV as the training
  pairs are (a network's own float luma of the RGB set differs in the last bits);
* every other kind: the set's own RGB uint8 pixels; a classical method converts them to the same OpenCV
  luma, a refinement aligns on its own channel (max(R, G, B));
* a ``network`` in batches runs its module on the channels-last tensor of the stacked uint8 patches
  (:func:`predict_patches`), the path the shipped models' numbers were measured with
  (:meth:`prgflow.estimator.Estimator.estimate` makes the tensor contiguous first, which moves the
  predictions by about 1e-5 paper px), unless it pre-smooths noisy pairs (``card.presmooth``), which happens
  in its ``estimate``; ``one_pair_per_call`` calls ``estimate`` for every kind.

Timing covers the estimator's calls alone (the set's conversion to its input excluded):
``ms_per_pair`` CPU milliseconds per pair (the calling thread's with ``one_pair_per_call``, which also holds
OpenCV and PyTorch to one thread, as the paper's single-threaded timings; the whole process's otherwise),
``ms_wall_per_pair`` wall-clock milliseconds per pair.
"""

from __future__ import annotations

import sys
import time
from contextlib import nullcontext
from dataclasses import asdict, dataclass, fields
from typing import Callable, Sequence, Union

import numpy as np

from prgflow.data.frozen import DEFAULT_N, DEFAULT_SEED, SET_NAMES, FrozenSet, frozen_set
from prgflow.errors import InputError
from prgflow.estimators.registry import create_estimator
from prgflow.evaluation.per_image import per_image_rows
from prgflow.metrics import FAILURE_THRESHOLD_PX, ErrorSummary, summarize

DEFAULT_BATCH = 64  # pairs per call when batched
SetLike = Union[str, FrozenSet]
HEAD_KEYS = ("model", "set", "gamma", "da", "source")
TIMING_KEYS = ("ms_per_pair", "ms_wall_per_pair")


@dataclass(frozen=True)
class EvalRow:
    """One estimator on one frozen set (or, with ``image``, on the pairs of one of its source images).

    Errors in paper px (:class:`prgflow.metrics.ErrorSummary`: medians are the paper's numbers); timing as
    the module docstring; ``start_share``: for a refined estimator, the share of pairs each start won
    (``{"inner": 0.93, "search": 0.07}``).  Per-image rows carry no timing.
    """

    model: str
    set: str
    gamma: str
    da: bool
    source: str
    n: int
    e_scale: float
    e_trans: float
    e_trans_true_px: float
    e_scale_mean: float
    e_trans_mean: float
    e_scale_p90: float
    e_trans_p90: float
    failure_rate: float
    failure_threshold_px: float
    no_estimate_rate: float
    ms_per_pair: float | None = None
    ms_wall_per_pair: float | None = None
    start_share: dict[str, float] | None = None
    image: str | None = None

    def summary(self) -> ErrorSummary:
        return ErrorSummary(**{f.name: getattr(self, f.name) for f in fields(ErrorSummary)})

    def as_dict(self, timing: bool = True) -> dict:
        """The row as JSON-ready keys: the set, its image (per-image rows), the errors, then what is known of
        timing (``timing=False`` leaves it out: a published ``eval.json`` holds only reproducible numbers)
        and the start shares."""
        d = asdict(self)
        out = {k: d.pop(k) for k in HEAD_KEYS}
        image = d.pop("image")
        if image is not None:
            out["image"] = image
        out.update((k, v) for k, v in d.items() if v is not None and (timing or k not in TIMING_KEYS))
        return out


@dataclass(frozen=True)
class Prediction:
    """An estimator's labels for every pair of a set, and what they cost."""

    h: np.ndarray  # [N, 3] s, tx, ty; NaN rows = no estimate
    ms_per_pair: float  # CPU ms per pair (see the module docstring)
    ms_wall_per_pair: float
    starts: np.ndarray | None = None  # [N] which start won each pair (refined estimators), else None


# ---------------------------------------------------------------- the per-kind rules

Inputs = Callable[[FrozenSet, object], tuple[np.ndarray, np.ndarray]]
BatchRun = Callable[[object, np.ndarray, np.ndarray], tuple[np.ndarray, "np.ndarray | None"]]


def _network_inputs(fs: FrozenSet, est) -> tuple[np.ndarray, np.ndarray]:
    return fs.inputs(grey=est.card.grey)  # OpenCV luma rounded to uint8, as the training pairs


def _own_pixels(fs: FrozenSet, est) -> tuple[np.ndarray, np.ndarray]:
    return fs.p1, fs.p2


INPUTS: dict[str, Inputs] = {"network": _network_inputs, "runtime": _network_inputs}  # other kinds: _own_pixels


def predict_patches(model, p1: np.ndarray, p2: np.ndarray, batch_size: int = DEFAULT_BATCH) -> np.ndarray:
    """A PRGFlow module's final predictions ``[N, n_out]`` (float64) for uint8 patches ``[N, 128, 128, C]``.

    The stacked patches go in as a channels-last view (``permute`` of ``[N, H, W, 2C]``), divided by 255;
    the module runs in eval mode on its parameters' device and gets its train / eval mode back.
    """
    import torch

    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    out = []
    try:
        with torch.no_grad():
            for i in range(0, len(p1), batch_size):
                x = np.concatenate([p1[i : i + batch_size], p2[i : i + batch_size]], axis=-1)
                xt = torch.from_numpy(np.ascontiguousarray(x)).permute(0, 3, 1, 2).float().div_(255.0).to(device)
                out.append(model(xt)[-1].double().cpu().numpy())
    finally:
        model.train(was_training)
    return np.concatenate(out, axis=0)


def _estimate(est, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, None]:
    return np.asarray(est.estimate(p1, p2), np.float64).reshape(len(p1), 3), None


def _refined(est, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    with_starts = getattr(est, "estimate_with_starts", None)  # which start won, where the estimator says
    if with_starts is None:
        return _estimate(est, p1, p2)
    h, starts = with_starts(p1, p2)
    return np.asarray(h, np.float64).reshape(len(p1), 3), np.asarray(starts, dtype=object)


def _network_module(est, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, None]:
    model = getattr(est, "model", None)  # a network estimator without its module runs its estimate
    if model is None or getattr(est, "presmooth", None) is not None:  # pre-smoothing lives in its estimate
        return _estimate(est, p1, p2)
    return predict_patches(model, p1, p2, batch_size=len(p1))[:, :3], None


BATCH_RUNS: dict[str, BatchRun] = {"network": _network_module, "refined": _refined}  # other kinds: _estimate
ONE_PAIR_RUNS: dict[str, BatchRun] = {"refined": _refined}  # other kinds: _estimate
# kinds whose methods take one pair per call anyway: `prgflow eval` times them on one thread, as the paper
ONE_PAIR_KINDS = ("classical",)


class SingleThreaded:
    """Hold OpenCV and PyTorch (where an estimator loaded it; it is never imported here) to one thread,
    restoring the previous settings."""

    def __enter__(self) -> None:
        import cv2

        self._torch_module = sys.modules.get("torch")
        self._cv = cv2.getNumThreads()
        cv2.setNumThreads(1)
        if self._torch_module is not None:
            self._torch = self._torch_module.get_num_threads()
            self._torch_module.set_num_threads(1)

    def __exit__(self, *exc: object) -> None:
        import cv2

        cv2.setNumThreads(self._cv)
        if self._torch_module is not None:
            self._torch_module.set_num_threads(self._torch)


# ---------------------------------------------------------------- the loop


def resolve(estimator):
    """A :class:`~prgflow.estimators.PairEstimator` as given, or the one a name resolves to."""
    if isinstance(estimator, str):
        return create_estimator(estimator)
    if not callable(getattr(estimator, "estimate", None)) or getattr(estimator, "card", None) is None:
        raise InputError(f"cannot evaluate {estimator!r}: give an estimator name or a PairEstimator (.card, .estimate)")
    return estimator


def predict(estimator, fs: FrozenSet, batch: int = DEFAULT_BATCH, one_pair_per_call: bool = False,
            progress: bool = False) -> Prediction:
    """``estimator``'s labels for every pair of ``fs``, fed and run by its kind's rules (module docstring)."""
    est = resolve(estimator)
    if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
        raise InputError(f"batch must be a positive number of pairs, got {batch!r}")
    kind = est.card.kind
    p1, p2 = INPUTS.get(kind, _own_pixels)(fs, est)
    step = 1 if one_pair_per_call else int(batch)
    run = (ONE_PAIR_RUNS if one_pair_per_call else BATCH_RUNS).get(kind, _estimate)
    chunks = range(0, len(fs), step)
    if progress:
        from tqdm import tqdm

        chunks = tqdm(chunks, desc=f"{est.name} {fs.name}", unit="pair" if step == 1 else "batch", leave=False)
    clock = time.thread_time if one_pair_per_call else time.process_time
    hs, starts = [], []
    with SingleThreaded() if one_pair_per_call else nullcontext():
        t0, c0 = time.perf_counter(), clock()
        for lo in chunks:
            h, s = run(est, p1[lo : lo + step], p2[lo : lo + step])
            hs.append(h)
            starts.append(s)
        cpu, wall = clock() - c0, time.perf_counter() - t0
    n = max(len(fs), 1)
    won = None if any(s is None for s in starts) else np.concatenate(starts)
    return Prediction(np.concatenate(hs), 1e3 * cpu / n, 1e3 * wall / n, won)


def start_shares(starts: np.ndarray) -> dict[str, float]:
    """``{start: share of pairs}``, starts in sorted order."""
    names = [str(s) for s in starts]
    return {k: names.count(k) / len(names) for k in sorted(set(names))}


def set_row(name: str, fs: FrozenSet, pred: Prediction, threshold_px: float = FAILURE_THRESHOLD_PX) -> EvalRow:
    """The row of one set from its predictions."""
    s = summarize(pred.h[:, :3], fs.labels, threshold_px)
    share = None if pred.starts is None else start_shares(pred.starts)
    return EvalRow(name, fs.name, fs.gamma, fs.da, fs.source, **s.as_dict(), ms_per_pair=pred.ms_per_pair,
                   ms_wall_per_pair=pred.ms_wall_per_pair, start_share=share)


def evaluate(
    estimator,
    sets: Sequence[SetLike] = SET_NAMES,
    n: int = DEFAULT_N,
    source: str = "embedded:test",
    seed: int = DEFAULT_SEED,
    batch: int = DEFAULT_BATCH,
    one_pair_per_call: bool = False,
    per_image: bool = False,
    progress: bool = True,
    name: str | None = None,
    threshold_px: float = FAILURE_THRESHOLD_PX,
) -> list[EvalRow]:
    """One :class:`EvalRow` per set (and, with ``per_image``, one per source image of each set after it).

    ``estimator``: a :class:`~prgflow.estimators.PairEstimator` or a name of
    :func:`~prgflow.estimators.create_estimator`.  ``sets``: frozen-set names, built with ``n``, ``source``
    and ``seed`` (:func:`prgflow.data.frozen_set`), or :class:`FrozenSet` objects used as they are.
    ``batch`` pairs per call, or one with ``one_pair_per_call`` (OpenCV and PyTorch then on one thread);
    ``name``: the rows' ``model`` (default the estimator's name); ``threshold_px``: the failure threshold on
    ``E_scale + E_trans``.
    """
    est = resolve(estimator)
    label = est.name if name is None else name
    rows: list[EvalRow] = []
    for s in sets:
        fs = s if isinstance(s, FrozenSet) else frozen_set(s, n, source, seed)
        pred = predict(est, fs, batch, one_pair_per_call, progress)
        rows.append(set_row(label, fs, pred, threshold_px))
        if per_image:
            head = {"model": label, "set": fs.name, "gamma": fs.gamma, "da": fs.da, "source": fs.source}
            rows.extend(EvalRow(**r) for r in per_image_rows(pred.h, fs, head))
    return rows
