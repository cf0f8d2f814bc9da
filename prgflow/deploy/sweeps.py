"""Width and depth sweeps of VanillaNet_1 (PSx1), paper Fig. "DiffDeepAndWide".

The paper does not define its depth and width steps; here
``depth = 5 r``: each of VanillaNet's five stride-2 stages (128 px -> 4 px) gets
``r`` conv-BN-ReLU layers (the first takes the stride, the others are 3x3,
stride 1), and ``width`` is the first stage's channel count (stages use
``width x (1, 2, 4, 8, 8)``, prgflow.models.blocks.registry).  Fig. (a) varies
``r`` at a fixed width, (b) the width at ``r = 1``, (c) both together.
"""

from __future__ import annotations

from dataclasses import dataclass

from torch import nn

from prgflow.errors import InputError
from prgflow.optional import pyplot

DEPTHS = (1, 2, 3, 4)  # layers per stage
WIDTHS = (4, 8, 16, 32, 64)
FIXED_WIDTH = 16
BOTH = ((1, 8), (2, 16), (3, 32), (4, 64))


def vanilla_ps1(layers_per_stage: int, width: int, hidden: int = 128) -> nn.Module:
    """One PS block of VanillaNet with ``5 x layers_per_stage`` conv layers, in a PRGFlow stack."""
    from prgflow.models.blocks.registry import FINAL_SPATIAL, STAGE_MULTIPLIERS
    from prgflow.models.layers import RegressionHead, conv_bn_relu
    from prgflow.models.stack import PRGFlowNet

    if layers_per_stage < 1 or width < 1:
        raise InputError(f"need at least one layer per stage and width >= 1, got {layers_per_stage}, {width}")
    layers, c = [], 2
    for mult in STAGE_MULTIPLIERS:
        for i in range(layers_per_stage):
            layers.append(conv_bn_relu(c, width * mult, 3, stride=2 if i == 0 else 1))
            c = width * mult
    block = nn.Sequential(*layers, RegressionHead(c, FINAL_SPATIAL, hidden, 3))
    return PRGFlowNet([block], ("PS",), in_channels=1)


@dataclass(frozen=True)
class SweepPoint:
    sweep: str  # "depth", "width" or "both"
    layers_per_stage: int
    width: int

    @property
    def depth(self) -> int:
        return 5 * self.layers_per_stage


def sweep_points() -> list[SweepPoint]:
    pts = [SweepPoint("depth", r, FIXED_WIDTH) for r in DEPTHS]
    pts += [SweepPoint("width", 1, w) for w in WIDTHS]
    pts += [SweepPoint("both", r, w) for r, w in BOTH]
    return pts


def run_sweeps(runtimes: tuple[str, ...], threads: tuple[int, ...], warmup: int = 10, repeats: int = 5,
               round_s: float = 0.15, workdir: str = "") -> list[dict]:
    """FPS (batch 1) of every sweep point on each runtime and thread count."""
    from prgflow.deploy.loading import LoadedModel, randomize_zero_layers
    from prgflow.deploy.runtimes import RUNTIMES
    from prgflow.deploy.runner import RuntimeConfig
    from prgflow.deploy.speed import benchmark_inputs, machine_name, resolve_threads, time_call
    from prgflow.models import count_flops, count_params

    machine, rows = machine_name(), []
    x = benchmark_inputs(1, 1)
    for p in sweep_points():
        net = randomize_zero_layers(vanilla_ps1(p.layers_per_stage, p.width)).eval()
        model = LoadedModel(net, f"vanilla1-ps1-d{p.depth}-w{p.width}", 1, pretrained=False)
        for rt in runtimes:
            for t in threads:
                n = resolve_threads(t)
                runner = RUNTIMES.get(rt)(model, RuntimeConfig(threads=n, workdir=workdir))
                tm = time_call(lambda: runner(x), warmup, repeats, round_s)
                rows.append(dict(sweep=p.sweep, depth=p.depth, width=p.width, params=count_params(net),
                                 gflop_per_pair=count_flops(net, 1) / 1e9, runtime=rt, threads=n,
                                 fps=1e3 / tm.median_ms, latency_ms=tm.median_ms, latency_p10_ms=tm.p10_ms,
                                 latency_p90_ms=tm.p90_ms, machine=machine))
    return rows


def plot_sweeps(rows: list[dict], path: str) -> None:
    """Three panels (depth only, width only, both): parameters vs FPS, one line per runtime x threads."""
    plt = pyplot("the sweep plot")

    from prgflow.io_utils import atomic_path

    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
    for ax, sweep, title in zip(axes, ("depth", "width", "both"), ("(a) depth only", "(b) width only", "(c) depth and width")):
        sel = [r for r in rows if r["sweep"] == sweep]
        for key in sorted({(r["runtime"], r["threads"]) for r in sel}):
            pts = sorted((r["params"], r["fps"], r["depth"], r["width"]) for r in sel if (r["runtime"], r["threads"]) == key)
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=f"{key[0]}, {key[1]} thr")
            for p in pts:
                ax.annotate(f"d{p[2]} w{p[3]}", (p[0], p[1]), fontsize=6)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("parameters")
        ax.set_title(title)
    axes[0].set_ylabel("FPS (batch 1)")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"VanillaNet1 PSx1 sweeps; {rows[0]['machine'] if rows else ''}", fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format=path.rsplit(".", 1)[-1])
    plt.close(fig)
