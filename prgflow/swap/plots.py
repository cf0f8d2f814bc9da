"""SWAP figures (presentation layer): weight vs FPS bubbles (paper Figs. 7-12 style)
and the hover power pies of Fig. "Power"."""

from __future__ import annotations

import numpy as np

from prgflow.io_utils import atomic_path
from prgflow.optional import pyplot
from prgflow.swap.recommend import FpsEntry
from prgflow.swap.tables import Board, quadrotor_table


def bubble_radius(volume_cm3: float | np.ndarray, scale: float = 6.0) -> np.ndarray:
    """Circle radius (points) proportional to log(volume); +1 keeps sub-cm^3 boards visible."""
    return scale * np.log1p(np.asarray(volume_cm3, dtype=np.float64))


def plot_weight_vs_fps(entries: list[FpsEntry], boards: dict[str, Board], path: str, title: str = "") -> None:
    """Weight (g, log x) vs FPS (log y); marker radius proportional to log volume; one colour per runtime."""
    plt = pyplot("the weight-vs-FPS plot")

    fig, ax = plt.subplots(figsize=(7, 5))
    runtimes = sorted({e.runtime for e in entries})
    colours = dict(zip(runtimes, plt.cm.tab10.colors))
    for e in entries:
        b = boards[e.board]
        r = float(bubble_radius(b.volume_cm3))
        ax.scatter(b.weight_g, e.fps, s=r**2, color=colours[e.runtime], alpha=0.5, edgecolors="k")
        ax.annotate(f"{b.name}\n{e.model}", (b.weight_g, e.fps), fontsize=6, ha="center")
    for rt in runtimes:
        ax.scatter([], [], color=colours[rt], label=rt)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("computer weight (g)")
    ax.set_ylabel("FPS (pairs/s, batch 1)")
    ax.set_title(title or "Weight vs FPS (radius ~ log volume)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format=path.rsplit(".", 1)[-1])
    plt.close(fig)


def power_split() -> list[dict[str, float]]:
    """Per frame of Table "QuadConfig": motor power (hover without computer), autonomy overhead, g/W.

    The overhead ``P_auto - P_manual`` is what the computer costs (its draw plus the
    extra motor power to lift it); efficiency = total weight / autonomous hover power.
    """
    out = []
    for q in quadrotor_table():
        out.append(dict(size_mm=q.size_mm, motors_w=q.hover_power_w, overhead_w=q.auto_hover_power_w - q.hover_power_w,
                        total_w=q.auto_hover_power_w, efficiency_g_per_w=q.total_weight_g / q.auto_hover_power_w))
    return out


def plot_power_pies(path: str) -> None:
    """Fig. "Power" style: total hover power vs frame size, one pie per frame, radius ~ g/W."""
    plt = pyplot("the power pie chart")

    rows = power_split()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    xs = np.arange(len(rows))
    ymax = max(r["total_w"] for r in rows) * 1.25
    ax.set_xlim(-0.7, len(rows) - 0.3)
    ax.set_ylim(0, ymax)
    for x, r in zip(xs, rows):
        radius = 0.12 + 0.06 * r["efficiency_g_per_w"]  # in axes-x units
        inset = ax.inset_axes([x - radius, r["total_w"] - radius * ymax / len(rows), 2 * radius, 2 * radius * ymax / len(rows)],
                              transform=ax.transData)
        inset.pie([r["motors_w"], r["overhead_w"]], colors=["tab:red", "tab:blue"], startangle=90)
        inset.set_aspect("equal")
        ax.annotate(f"{r['efficiency_g_per_w']:.1f} g/W", (x, r["total_w"]), xytext=(0, 24), textcoords="offset points",
                    ha="center", fontsize=7)
    ax.set_xticks(xs, [f"{r['size_mm']:g}" for r in rows])
    ax.set_xlabel("quadrotor size (mm)")
    ax.set_ylabel("autonomous hover power (W)")
    ax.set_title("Hover power: motors (red) vs autonomy overhead (blue); paper's Table QuadConfig")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format=path.rsplit(".", 1)[-1])
    plt.close(fig)
