"""Flight entries: ``prgflow fly`` on the five simulated trajectories (the paper's Table TrajEval), with and without fusion.

``prgflow fly`` writes its plots as ``TRAJECTORY-ESTIMATOR[-noise].png`` in ``--out``; the committed
plots are some of them, renamed (``Copy`` steps).  The Markdown pages beside the JSON rows are
hand-written around the table the command prints: listed as ``pages``, never written here.
Quick variants fly one second of each flight (the circle only, where the plots allow).
"""

from __future__ import annotations

from prgflow.estimators.registry import DEFAULT_ESTIMATOR
from prgflow.results.entry import Copy, Entry, prgflow, results
from prgflow.results.registry import register

R = "{out}/docs/results"
QUICK = "--duration 1"
SHIPPED_REFINED = DEFAULT_ESTIMATOR  # the default of prgflow fly: the shipped graph of resnet4-t2s2-large, refined


def plot(trajectory: str, estimator: str, noise: bool, name: str) -> Copy:
    return Copy(f"{{work}}/fly/{trajectory}-{estimator}{'-noise' if noise else ''}.png", f"docs/results/{name}")


SIDE_BY_SIDE_PLOTS = (
    plot("circle", "fft", False, "fly_circle_fft.png"),
    plot("circle", "oracle", False, "fly_circle_oracle.png"),
    plot("circle", "px4flow", True, "fly_circle_px4flow_noise.png"),
    plot("figure8", "fft", False, "fly_figure8_fft.png"),
    plot("line", "fft", False, "fly_line_fft.png"),
    plot("moon", "fft", False, "fly_moon_fft.png"),
    plot("square", "fft", False, "fly_square_fft.png"),
)
REFINED_PLOTS = (
    plot("circle", SHIPPED_REFINED, True, "fly_circle_refined_noise.png"),
    plot("moon", SHIPPED_REFINED, True, "fly_moon_refined_noise.png"),
)
REFINED_ESTIMATORS = f"{SHIPPED_REFINED} resnet4-t2s2-large fft surf px4flow"


def fusion(name: str, stem: str, args: str, quick_args: str, minutes: float) -> Entry:
    def step(flights: str) -> object:
        return prgflow(f"fly {flights} {args} --json {R}/{stem}.json --out {{work}}/fly --no-plot")

    return Entry(
        name=name, kind="benchmark",
        summary=f"the five flights with and without the error-state Kalman filter: {args}",
        outputs=results(f"{stem}.json"), steps=(step("--all"),), quick=(step(quick_args),),
        weights=("resnet4-t2s2-large",), minutes=minutes, source="docs/fusion.md",
    )


register(
    Entry(
        name="fly-side-by-side", kind="benchmark",
        summary="the five simulated flights, oracle, PX4Flow, Fourier-Mellin and SIFT, with and without camera noise",
        outputs=results("fly_side_by_side.json") + tuple(c.dst for c in SIDE_BY_SIDE_PLOTS),
        steps=(prgflow(f"fly --all --both-noise --estimator oracle px4flow fft surf --json {R}/fly_side_by_side.json "
                       "--out {work}/fly"),) + SIDE_BY_SIDE_PLOTS,
        quick=(prgflow(f"fly --all --both-noise {QUICK} --estimator oracle px4flow fft surf --json {R}/fly_side_by_side.json "
                       "--out {work}/fly"),) + SIDE_BY_SIDE_PLOTS,
        extras=("matplotlib",), minutes=20, pages=results("fly.md"),
        source="docs/results/fly.md",
        note="fly.md quotes the printed table around a hand-written header",
    ),
    Entry(
        name="fly-refined", kind="benchmark",
        summary="the five simulated flights: the refined shipped network beside the network alone and the classical flows",
        outputs=results("fly_refined.json") + tuple(c.dst for c in REFINED_PLOTS),
        steps=(prgflow(f"fly --all --both-noise --estimator {REFINED_ESTIMATORS} --out {{work}}/fly "
                       f"--json {R}/fly_refined.json"),) + REFINED_PLOTS,
        quick=(prgflow(f"fly --trajectory circle --both-noise {QUICK} --estimator {REFINED_ESTIMATORS} --out {{work}}/fly "
                       f"--json {R}/fly_refined.json"),) + REFINED_PLOTS[:1],
        quick_outputs=results("fly_refined.json") + (REFINED_PLOTS[0].dst,),
        weights=("resnet4-t2s2-large",), extras=("matplotlib",), minutes=35, pages=results("fly_refined.md"),
        source="docs/results/fly_refined.md, docs/refinement.md",
        note="fly_refined.md quotes the printed table (and the README and docs/refinement.md quote it)",
    ),
    fusion("fusion-none", "fusion_none", "--both-noise --estimator resnet4-t2s2-large fft --fusion none",
           f"--trajectory circle {QUICK}", 15),
    fusion("fusion-eskf", "fusion_eskf", "--both-noise --estimator resnet4-t2s2-large fft --fusion eskf",
           f"--trajectory circle {QUICK}", 15),
    fusion("fusion-seed1", "fusion_seed1", "--seed 1 --estimator resnet4-t2s2-large fft --fusion none eskf",
           f"--trajectory circle {QUICK}", 12),
    fusion("fusion-refined", "fusion_refined", "--both-noise --fusion none eskf", f"--trajectory circle {QUICK}", 25),
)
