"""Calibrate the per-pair confidence and check it on the frozen test sets.

Calibration pairs: the frozen-set recipe on the *procedural validation* images
(``procedural-val``, never used for training or testing), gamma1 clean and DA,
scored with every estimator of ``estimators`` (pooled, so the curve covers good
and bad alignments).  Test: the same estimators on the embedded test sets;
one reliability table per estimator and set, and the expected calibration
error (ECE).  Pure orchestration (no printing): :mod:`prgflow.cli.bench` prints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prgflow.data import frozen_set
from prgflow.metrics import COMPONENT_THRESHOLD_PX as COMPONENT_FAIL_PX, pair_errors
from prgflow.optional import pyplot
from prgflow.refinement.confidence import (
    Calibration,
    certifiability_batch,
    confidence_from_zncc,
    expected_calibration_error,
    fit_calibration,
    reliability,
)
from prgflow.refinement.lucas_kanade import alignment_score


@dataclass(frozen=True)
class ConfidenceBenchConfig:
    estimators: tuple[str, ...] = ("resnet4-t2s2-large", "resnet4-t2s2-large+lk", "fft")
    calibration_sets: tuple[str, ...] = ("gamma1-clean", "gamma1-da")
    calibration_source: str = "procedural-val"
    test_sets: tuple[str, ...] = ("gamma1-clean", "gamma1-da", "gamma2-clean", "gamma2-da")
    test_source: str = "embedded:test"
    n: int = 500
    good_px: float = 2.0


def score_set(estimator_name: str, set_name: str, n: int, source: str) -> tuple[np.ndarray, np.ndarray, tuple]:
    """``(zncc [n], (E_scale [n], E_trans [n]), (v1, v2, preds))``: the ZNCC under each estimate, its errors (inf =
    no estimate), and the patches the score is taken on ``[n, H, W]`` (the refinement's alignment channel,
    :func:`prgflow.refinement.hybrid.alignment_patches`) with the estimates (for the certifiability).

    Every estimator gets the set's own pixels and converts them as it does everywhere; the score is taken on the
    same channel for all of them, so one calibration serves every estimator."""
    from prgflow.estimators import one_pair_estimator
    from prgflow.refinement.hybrid import HybridConfig, alignment_patches

    fs = frozen_set(set_name, n, source)
    base = one_pair_estimator(estimator_name)
    preds = np.stack([base.estimate(fs.p1[k], fs.p2[k]) for k in range(len(fs))])
    v1, v2 = alignment_patches(fs.p1, fs.p2, HybridConfig().align_channel)
    zn = np.array([alignment_score(v1[k], v2[k], preds[k])[0] for k in range(len(fs))])
    return zn, pair_errors(preds, fs.labels), (v1, v2, preds)


def run_confidence_bench(cfg: ConfidenceBenchConfig, progress=lambda it, **kw: it) -> dict:
    import cv2
    import torch

    torch.set_num_threads(1)  # one pair at a time: more threads only contend
    cv2.setNumThreads(1)
    cal_z, cal_e = [], []
    jobs = [(e, s) for e in cfg.estimators for s in cfg.calibration_sets]
    for est, s in progress(jobs, desc="calibration"):
        z, (es, et), _ = score_set(est, s, cfg.n, cfg.calibration_source)  # the logistic is fitted on the ZNCC alone
        e = es + et
        cal_z.append(z)
        cal_e.append(e)
    cal = fit_calibration(np.concatenate(cal_z), np.concatenate(cal_e), cfg.good_px,
                          fitted_on=f"{cfg.calibration_source} {'+'.join(cfg.calibration_sets)}, n={cfg.n} each, "
                                    f"pooled over {', '.join(cfg.estimators)}")
    tests = []
    jobs = [(e, s) for e in cfg.estimators for s in cfg.test_sets]
    for est, s in progress(jobs, desc="test"):
        z, (es, et), (v1, v2, preds) = score_set(est, s, cfg.n, cfg.test_source)
        e = es + et
        conf = confidence_from_zncc(z, cal, certifiability_batch(v1, v2, preds, cal))
        rows = reliability(conf, e, cfg.good_px)
        kept = conf >= 0.5
        fail2 = (es > COMPONENT_FAIL_PX) | (et > COMPONENT_FAIL_PX)  # the robustness benchmark's failure
        tests.append({
            "estimator": est, "set": s, "n": len(z), "ece": expected_calibration_error(rows), "rows": rows,
            "zncc": z.tolist(), "error_px": np.where(np.isfinite(e), e, -1.0).tolist(),
            "good_rate_all": float(np.mean(e <= cfg.good_px)),
            "kept_share_conf_0.5": float(kept.mean()),
            "median_error_kept": float(np.median(e[kept])) if kept.any() else float("nan"),
            "failure_rate_all": float(np.mean(e > 10)), "failure_rate_kept": float(np.mean(e[kept] > 10)) if kept.any() else float("nan"),
            "fail_either_2px_all": float(fail2.mean()),
            "fail_either_2px_kept": float(fail2[kept].mean()) if kept.any() else float("nan"),
        })
    return {"calibration": cal.as_dict(), "config": cfg.__dict__, "tests": tests}


def plot_reliability(doc: dict, path: str) -> None:
    """Left: error vs ZNCC per estimator (test sets); right: reliability diagram (confidence vs observed good rate)."""
    plt = pyplot("the reliability plot")

    from prgflow.io_utils import atomic_path

    cal = Calibration(**doc["calibration"])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    colours = {}
    for t in doc["tests"]:
        c = colours.setdefault(t["estimator"], f"C{len(colours)}")
        z = np.asarray(t["zncc"], float)
        e = np.asarray(t["error_px"], float)
        ok = np.isfinite(z) & (e >= 0)
        ax1.scatter(np.clip(1 - z[ok], 1e-6, 2), np.maximum(e[ok], 1e-3), s=3, alpha=0.3, color=c,
                    label=t["estimator"] if t["set"] == doc["tests"][0]["set"] else None)
    ax1.set_xscale("log")
    ax1.set_yscale("log")
    ax1.invert_xaxis()
    ax1.axhline(cal.good_px, color="k", lw=0.8, ls="--")
    ax1.set_xlabel("1 - ZNCC of the aligned patches (right = better aligned)")
    ax1.set_ylabel("E_scale + E_trans (paper px)")
    ax1.set_title("error vs alignment score, embedded test sets")
    ax1.legend(markerscale=4, fontsize=8)
    ax2.plot([0, 1], [0, 1], color="k", lw=0.8)
    for est, c in colours.items():
        rows = [r for t in doc["tests"] if t["estimator"] == est for r in t["rows"]]
        conf = np.array([r["mean_confidence"] for r in rows])
        good = np.array([r["good_rate"] for r in rows])
        n = np.array([r["n"] for r in rows], float)
        ax2.scatter(conf, good, s=10 + 200 * n / n.max(), color=c, alpha=0.6, label=est)
    ax2.set_xlabel(f"confidence = predicted P(error <= {cal.good_px:g} px)")
    ax2.set_ylabel("observed share with error <= %g px" % cal.good_px)
    ax2.set_title("reliability (bins of 0.1; circle area = pairs)")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
