"""Benchmark entries on the frozen sets: the paper's tables, the classical baselines, robustness, confidence, per image.

Each command is the one the result file's own header (or the docs page that presents it) states;
where it differs, ``note`` says how and why.
"""

from __future__ import annotations

from prgflow.estimators.registry import DEFAULT_ESTIMATOR, DEFAULT_NETWORK
from prgflow.results.entry import Command, Entry, PythonCall, prgflow, results
from prgflow.results.registry import register

R = "{out}/docs/results"
ROBUST = DEFAULT_ESTIMATOR  # the robustness claim is the default estimator's (the shipped graph, refined)
PAPER_TABLES = ("DiffWarping", "DiffInputs", "DiffLossFunc", "DiffCompression", "DiffArchLarge", "DiffArchSmall", "TradMethods")
EXPERIMENTS = ("experiments {table} --budget-steps {steps} --batch-size {batch} --lr 0.0005 --schedule cosine --eval-pairs {pairs} "
               "--source embedded:train+procedural --threads 1 --runs-dir {runs} --out {results}")
CASCADE_WEIGHTS = ("resnet4-t2s2-large", "vanilla4-t2s2-large-gamma2", "vanilla4-t2s2-small-half-gamma2")
REFINEMENT_METHODS = "identity,fft,surf,orb,fast,brisk,harris,ecc,resnet4-t2s2-large,resnet4-t2s2-large+lk,fft+lk"


def validation_ab(name: str, summary: str, flag: str, stems: tuple[str, str], n: int, args: str, quick_args: str,
                  minutes: float, source: str) -> Entry:
    """An A/B on the validation photographs: one ``bench robustness`` run as is (``stems[0]``) and with ``flag``
    (``stems[1]``); the quick variant runs on the embedded training photographs."""
    def steps(src: str, count: int, estimators: str) -> tuple[Command, ...]:
        return tuple(prgflow(f"bench robustness --source {src} --n {count} --baselines '' --estimators {estimators}"
                             f"{option} --fresh --json {R}/robustness/{stem}.json --md {R}/robustness/{stem}.md")
                     for option, stem in (("", stems[0]), (f" {flag}", stems[1])))

    return Entry(
        name=name, kind="benchmark", summary=summary,
        outputs=results(*(f"robustness/{stem}.{ext}" for stem in stems for ext in ("json", "md"))),
        steps=steps("debian-photos:val", n, args), quick=steps("embedded:train", 2, quick_args),
        weights=("resnet4-t2s2-large",), minutes=minutes, source=source,
        note="needs the validation photographs (docs/data.md: the debian-photos source); the quick variant "
             "uses the embedded training photographs instead",
    )


def per_image(name: str, model: str, args: str, weights: tuple[str, ...]) -> Entry:
    def step(n: str) -> Command:
        return prgflow(f"eval {model} {args}{n} --per-image --json {R}/per_image/{name}.json", stdout=f"docs/results/per_image/{name}.txt")

    return Entry(
        name=f"per-image-{name}", kind="benchmark",
        summary=f"frozen-set errors of {model} split by the photograph each pair was cut from",
        outputs=results(f"per_image/{name}.json", f"per_image/{name}.txt"),
        steps=(step(""),), quick=(step(" --n 12"),), weights=weights, minutes=5,
        source="docs/findings.md (\"Where the shipped networks fail\")",
        note="the .txt is what the command prints; the docs' command wrote its --json to a scratch name",
    )


register(
    Entry(
        name="paper-tables", kind="benchmark",
        summary="the paper's tables DiffWarping ... TradMethods and Fig. AccCombined at 600 steps x batch 24 a run",
        outputs=results(*(f"{t}.{ext}" for t in PAPER_TABLES for ext in ("md", "csv")), "AccCombined.json", "AccCombined.png"),
        steps=(prgflow(EXPERIMENTS.format(table="all", steps=600, batch=24, pairs=200, runs="runs/experiments", results=R)),),
        quick=(prgflow(EXPERIMENTS.format(table="all", steps=1, batch=2, pairs=2, runs="{work}/runs", results=R)),),
        minutes=200, extras=("matplotlib",),
        source="each table's header (docs/results/DiffWarping.md, ...), docs/results/AccCombined.json, docs/findings.md",
        note="trains 32 runs; finished runs cached in runs/experiments are reused (the budget is part of each run's "
             "hash): delete that folder to retrain after a code change. docs/findings.md ran it with --jobs 2 (~100 min)",
    ),
    Entry(
        name="classical", kind="benchmark",
        summary="classical baselines on the frozen gamma1/gamma2 clean and DA sets, 1000 pairs (Table TradMethods)",
        outputs=results("classical.json", "classical.md"),
        steps=(prgflow(f"bench classical --n 1000 --json {R}/classical.json --markdown {R}/classical.md"),),
        quick=(prgflow(f"bench classical --n 2 --json {R}/classical.json --markdown {R}/classical.md"),),
        minutes=7, edited=results("classical.md"),
        source="docs/results/classical.md (header)",
        note="the recorded command also passed --machine \"2-core x86-64 CPU VM, no GPU\"; left out so that the table "
             "names the machine it ran on. classical.md adds a hand-written reading guide to the command's table",
    ),
    Entry(
        name="refinement-table", kind="benchmark",
        summary="classical baselines beside the shipped network and the Lucas-Kanade refined estimators, 500 pairs",
        outputs=results("refinement_table.json", "refinement_table.md"),
        steps=(prgflow(f"bench classical --n 500 --methods {REFINEMENT_METHODS} --json {R}/refinement_table.json "
                       f"--markdown {R}/refinement_table.md"),),
        quick=(prgflow(f"bench classical --n 2 --methods {REFINEMENT_METHODS} --json {R}/refinement_table.json "
                       f"--markdown {R}/refinement_table.md"),),
        weights=("resnet4-t2s2-large",), minutes=45, edited=results("refinement_table.md"),
        source="docs/results/refinement_table.md (header), docs/refinement.md",
        note="refinement_table.md adds a hand-written header (weights, machine, reading guide) to the command's table",
    ),
    Entry(
        name="robustness", kind="benchmark",
        summary="failure rates on every set, clean, DA and camera noise, 1000 pairs a set; then the severity sweep "
                "and the Lucas-Kanade basin, 200 pairs a set; then the network fed its patches as given "
                "(--no-presmooth), 1000 pairs a set",
        outputs=results("robustness/robustness.json", "robustness/robustness.md",
                        "robustness/sweep.json", "robustness/sweep.md", "robustness/sweep.png",
                        "robustness/network_raw.json", "robustness/network_raw.md"),
        steps=(prgflow(f"bench robustness --n 1000 --estimators resnet4-t2s2-large {ROBUST} "
                       f"--camera-noise --fresh --json {R}/robustness/robustness.json "
                       f"--md {R}/robustness/robustness.md"),
               prgflow(f"bench robustness --n 200 --estimators resnet4-t2s2-large {ROBUST} --severity 0,0.5,1,1.5 "
                       f"--camera-noise --measure-basin --fresh --json {R}/robustness/sweep.json "
                       f"--md {R}/robustness/sweep.md --plot {R}/robustness/sweep.png"),
               prgflow(f"bench robustness --n 1000 --baselines '' --estimators resnet4-t2s2-large --camera-noise "
                       f"--no-presmooth --fresh --json {R}/robustness/network_raw.json "
                       f"--md {R}/robustness/network_raw.md")),
        quick=(prgflow(f"bench robustness --n 2 --estimators resnet4-t2s2-large {ROBUST} "
                       f"--camera-noise --fresh --json {R}/robustness/robustness.json "
                       f"--md {R}/robustness/robustness.md"),
               prgflow(f"bench robustness --n 2 --estimators resnet4-t2s2-large {ROBUST} --severity 0,1 "
                       f"--camera-noise --measure-basin --fresh --json {R}/robustness/sweep.json "
                       f"--md {R}/robustness/sweep.md --plot {R}/robustness/sweep.png"),
               prgflow(f"bench robustness --n 2 --baselines '' --estimators resnet4-t2s2-large --camera-noise "
                       f"--no-presmooth --fresh --json {R}/robustness/network_raw.json "
                       f"--md {R}/robustness/network_raw.md")),
        weights=("resnet4-t2s2-large",), extras=("matplotlib",), minutes=55,
        source="docs/results/robustness/robustness.md, docs/results/robustness/sweep.md (headers), docs/robustness.md",
        note="--fresh: the benchmark's own row cache (its --json) does not know the weights, so a rerun after "
             "new weights must not reuse it",
    ),
    Entry(
        name="default-network", kind="benchmark",
        summary="the default network alone (the cascade DEFAULT_NETWORK) on every test set, clean, DA and camera "
                "noise, 1000 pairs a set; then beside its fine member alone on the validation photographs "
                "(debian-photos:val), 1000 pairs a set",
        outputs=results("robustness/default_network.json", "robustness/default_network.md",
                        "robustness/default_network_val.json", "robustness/default_network_val.md"),
        steps=(prgflow(f"bench robustness --n 1000 --baselines '' --estimators {DEFAULT_NETWORK} --camera-noise "
                       f"--fresh --json {R}/robustness/default_network.json --md {R}/robustness/default_network.md"),
               prgflow(f"bench robustness --source debian-photos:val --n 1000 --baselines '' --estimators "
                       f"resnet4-t2s2-large@ort-fp32 {DEFAULT_NETWORK} "
                       f"--sets gamma1-clean,gamma1-da,gamma2-clean,gamma2-da,flight-clean,flight-da --fresh "
                       f"--json {R}/robustness/default_network_val.json --md {R}/robustness/default_network_val.md")),
        quick=(prgflow(f"bench robustness --n 2 --baselines '' --estimators {DEFAULT_NETWORK} --sets gamma2-clean "
                       f"--camera-noise --fresh --json {R}/robustness/default_network.json "
                       f"--md {R}/robustness/default_network.md"),
               prgflow(f"bench robustness --source embedded:train --n 2 --baselines '' --estimators "
                       f"resnet4-t2s2-large@ort-fp32 {DEFAULT_NETWORK} --sets gamma2-clean --fresh "
                       f"--json {R}/robustness/default_network_val.json --md {R}/robustness/default_network_val.md")),
        weights=CASCADE_WEIGHTS, minutes=25,
        source="docs/robustness.md (\"The default network alone\")",
        note="the validation step needs the validation photographs (docs/data.md: the debian-photos source); the "
             "quick variant uses the embedded training photographs instead",
    ),
    validation_ab(
        "denoise-validation",
        "the default estimator with and without the refinement's noise-adaptive denoising on the validation "
        "photographs (debian-photos:val), 1000 DA pairs a set: what its setting was chosen on",
        "--no-denoise", ("denoise_val", "denoise_val_off"), n=1000,
        args=f"{ROBUST} --sets gamma1-da,gamma2-da,flight-da", quick_args=f"{ROBUST} --sets gamma1-da",
        minutes=15, source="docs/refinement.md (denoise.py)"),
    validation_ab(
        "presmooth-validation",
        "the network alone with and without noise-adaptive pre-smoothing on the validation photographs "
        "(debian-photos:val), 300 pairs a set, DA and camera noise at severity 0.5 / 1 / 1.5: what its ramp was "
        "chosen on",
        "--no-presmooth", ("presmooth_val", "presmooth_val_raw"), n=300,
        args="resnet4-t2s2-large --sets gamma1-clean,gamma1-da,gamma2-clean,gamma2-da,flight-da --camera-noise "
             "--severity 0.5,1,1.5",
        quick_args="resnet4-t2s2-large --sets gamma1-clean,gamma1-da --severity 1", minutes=5,
        source="docs/robustness.md"),
    Entry(
        name="confidence", kind="benchmark",
        summary="confidence calibration (the shipped coefficients) and its reliability plot, 300 pairs a set",
        outputs=results("confidence.png") + ("prgflow/refinement/confidence.json",),
        steps=(prgflow(f"bench confidence --n 300 --write-calibration {{out}}/prgflow/refinement/confidence.json "
                       f"--png {R}/confidence.png --json {{work}}/confidence.json"),),
        quick=(prgflow(f"bench confidence --n 4 --write-calibration {{out}}/prgflow/refinement/confidence.json "
                       f"--png {R}/confidence.png --json {{work}}/confidence.json"),),
        weights=("resnet4-t2s2-large",), extras=("matplotlib",), minutes=15,
        source="docs/refinement.md (\"Confidence: calibration and reliability\")",
        note="rewrites the shipped calibration prgflow/refinement/confidence.json, as the recorded command does; its "
             "--json (the table of docs/refinement.md) is not a committed file",
    ),
    # the network as trained (--no-presmooth): docs/findings.md is about what training gave it
    per_image("resnet4-t2s2-large", "resnet4-t2s2-large", "--sets gamma1-clean gamma1-da --no-presmooth",
              ("resnet4-t2s2-large",)),
    per_image("orb", "orb", "--sets gamma1-clean gamma1-da", ()),
    per_image("resnet4-t2s2-large_train_photos", "resnet4-t2s2-large",
              "--source embedded:train --sets gamma1-clean --no-presmooth", ("resnet4-t2s2-large",)),
    Entry(
        name="swap-power", kind="benchmark",
        summary="Fig. Power: hover power pies against frame size, from the paper's tables (no measurement)",
        outputs=results("swap.power.png"),
        steps=(PythonCall("prgflow.swap.plots:plot_power_pies", (f"{R}/swap.power.png",)),),
        quick=(PythonCall("prgflow.swap.plots:plot_power_pies", (f"{R}/swap.power.png",)),),
        extras=("matplotlib",), minutes=0.2,
        source="docs/swap.md",
        note="a library call, as docs/swap.md states it; no prgflow subcommand draws it",
    ),
)
