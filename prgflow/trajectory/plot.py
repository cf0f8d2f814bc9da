"""Estimate vs ground truth: top view and per axis (matplotlib, Agg; presentation layer)."""

from __future__ import annotations

import numpy as np

from prgflow.io_utils import atomic_path
from prgflow.optional import pyplot


def plot_trajectory(path: str, t: np.ndarray, est_aligned: np.ndarray, gt: np.ndarray, title: str) -> None:
    """Save a figure: top view (x-y) and x, y, z against time. Positions in metres, world frame of ``gt``."""
    plt = pyplot("the trajectory plot")

    fig = plt.figure(figsize=(11, 5.5))
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(gt[:, 0], gt[:, 1], "k-", lw=1.5, label="ground truth")
    ax.plot(est_aligned[:, 0], est_aligned[:, 1], "C3--", lw=1.2, label="estimate (aligned)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title, fontsize=9)
    for k, name in enumerate("xyz"):
        a = fig.add_subplot(3, 2, 2 * k + 2)
        a.plot(t - t[0], gt[:, k], "k-", lw=1.2)
        a.plot(t - t[0], est_aligned[:, k], "C3--", lw=1.0)
        a.set_ylabel(f"{name} (m)")
        if k == 2:
            a.set_xlabel("time (s)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
