"""The speed benchmark: latency and throughput per model x runtime x threads x batch.

Method: ``warmup`` untimed calls, then ``repeats`` timed rounds, each of as many
calls as fit in ``round_s``; per round the time per call; reported are the
median, the 10th and 90th percentiles over rounds.  Inputs are real pairs of
the frozen ``gamma1-clean`` set.  Achieved GFLOP/s = FLOPs per pair
(prgflow.models.count_flops: conv + linear, 2 per multiply-add) x pairs/s,
against (a) the host's measured fp32 SGEMM peak at the same thread count
(measured once per run: the best of a few 1024^3 PyTorch matmuls), reported as
``peak_fraction`` = achieved / measured peak, and (b) the nominal peak
``cores x GHz x FLOP/cycle`` (assumed 32 fp32 FLOP/cycle/core: two 256-bit FMA
pipes, e.g. AMD Zen 4, whose AVX-512 is double-pumped).  ``x_orb`` = pairs/s
over ORB's in the same run at the same thread count.

``pipeline=True`` adds one row of the flight pipeline itself: ``prgflow fly``'s
default estimator on its default flight (circle, no camera noise, seed 0), on
one thread (PyTorch and OpenCV), timed by the pipeline's own clock
(:attr:`prgflow.odometry.pipeline.OdometryResult.frames_per_s`: input frames per
second, frame rendering excluded).

Instruction sets: PyTorch honours ``ATEN_CPU_CAPABILITY`` (its own kernels),
``ONEDNN_MAX_CPU_ISA`` (oneDNN convolutions) and ``MKL_ENABLE_INSTRUCTIONS``
(MKL GEMM), all read at start-up, so each setting runs in a fresh subprocess.
ONNX Runtime documents no run-time switch (MLAS picks its kernels from CPUID;
onnxruntime issues #7010, #12479), so the "NoAVX" rows are PyTorch's.
"""

from __future__ import annotations

import json
import logging
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

from prgflow.errors import DeployError, InputError
from prgflow.io_utils import dumps_strict
from prgflow.table import Col, markdown_lines

log = logging.getLogger(__name__)

ISA_SETTINGS: dict[str, dict[str, str]] = {
    "native": {},
    "avx2": {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2", "MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "sse4": {"ATEN_CPU_CAPABILITY": "default", "ONEDNN_MAX_CPU_ISA": "SSE41", "MKL_ENABLE_INSTRUCTIONS": "SSE4_2"},
}
FLOP_PER_CYCLE_FP32 = 32  # per core, see module docstring (an assumption, printed with the results)


@dataclass(frozen=True)
class Timing:
    median_ms: float
    p10_ms: float
    p90_ms: float
    calls: int


@dataclass
class SpeedConfig:
    models: tuple[str, ...]
    runtimes: tuple[str, ...] = ("torch", "ort-fp32", "ort-int8")
    threads: tuple[int, ...] = (1, 0)  # 0 = all cores
    batches: tuple[int, ...] = (1, 32)
    warmup: int = 10
    repeats: int = 7
    round_s: float = 0.15
    baselines: tuple[str, ...] = ("orb", "fft")
    workdir: str = ""
    isa_settings: tuple[str, ...] = ()  # e.g. ("native", "avx2", "sse4"): PyTorch, batch 1, 1 thread
    machine: str = ""
    pipeline: bool = False  # add the flight pipeline's row (prgflow fly, default estimator and flight, 1 thread)
    pipeline_duration: float | None = None  # cut the flight to this many seconds (None = the whole flight)
    extra: dict = field(default_factory=dict)


def time_call(fn, warmup: int, repeats: int, round_s: float) -> Timing:
    """Median / p10 / p90 of the time per call (ms) over ``repeats`` rounds (:func:`time_interleaved` of one)."""
    return time_interleaved({"call": fn}, warmup, repeats, round_s)["call"]


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def cpu_ghz() -> float:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            mhz = [float(l.split(":")[1]) for l in f if l.startswith("cpu MHz")]
        return max(mhz) / 1e3 if mhz else float("nan")
    except OSError:
        return float("nan")


def machine_name() -> str:
    fl = cpu_flags()
    isa = "avx512_vnni" if "avx512_vnni" in fl else "avx512f" if "avx512f" in fl else "avx2" if "avx2" in fl else "sse"
    if "amx_bf16" in fl:
        isa += " + amx_bf16/int8" if "amx_int8" in fl else " + amx_bf16"
    return f"{cpu_model()}, {os.cpu_count()} cores @ {cpu_ghz():.2f} GHz, best ISA {isa}, {platform.system()} {platform.machine()}"


def resolve_threads(t: int) -> int:
    return t if t > 0 else (os.cpu_count() or 1)


def sgemm_peak_gflops(threads: int, n: int = 1024, tries: int = 5) -> float:
    """Measured fp32 GEMM throughput (PyTorch/MKL) at ``threads`` threads, the best of ``tries`` calls (after a
    warm-up): the host's practical peak.  The best, not the median, because other jobs on a shared host only
    ever slow a call down."""
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        a, b = torch.rand(n, n), torch.rand(n, n)
        torch.mm(a, b)
        best = float("inf")
        for _ in range(max(1, tries)):
            t0 = time.perf_counter()
            torch.mm(a, b)
            best = min(best, time.perf_counter() - t0)
    finally:
        torch.set_num_threads(old)
    return 2 * n**3 / max(best, 1e-9) / 1e9


def peak_fraction(flop_per_pair: float, pairs_per_s: float, peak_gflops: float) -> float:
    """Achieved share of the measured peak: ``FLOPs per pair x pairs/s / peak`` (NaN without a usable peak)."""
    if not (np.isfinite(peak_gflops) and peak_gflops > 0):
        return float("nan")
    return flop_per_pair * pairs_per_s / 1e9 / peak_gflops


def add_orb_ratios(rows: list[dict], reference: str = "orb") -> None:
    """``x_orb`` on every model and baseline row: its pairs/s over the ``reference`` baseline's at the same thread count, same run."""
    ref = {r["threads"]: r["pairs_per_s"] for r in rows if r.get("kind") == "classical" and r["model"] == reference}
    for r in rows:
        if r.get("kind") in ("deep", "classical") and r["threads"] in ref and ref[r["threads"]] > 0:
            r["x_orb"] = r["pairs_per_s"] / ref[r["threads"]]


def pipeline_row(machine: str, duration: float | None = None, trajectory: str = "circle") -> dict:
    """The flight pipeline on one thread: ``prgflow fly``'s default estimator on its default flight.

    ``frames_per_s`` (input frames per second, the pipeline's own clock, frame rendering excluded) is the
    number; ``pairs_per_s`` / ``latency_ms`` are per estimated pair (one every ``PipelineConfig.every`` frames),
    and ``seconds_per_frame_ms`` splits a frame's time into the pipeline's stages.
    """
    import cv2
    import torch

    from prgflow.odometry.flights import evaluate_flight
    from prgflow.odometry.flow_estimators import DEFAULT_ESTIMATOR, build_flow_estimator
    from prgflow.odometry.pipeline import PipelineConfig
    from prgflow.simulation import simulate_flight

    old_torch, old_cv = torch.get_num_threads(), cv2.getNumThreads()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    try:
        est = build_flow_estimator(DEFAULT_ESTIMATOR, None)
        log = simulate_flight(trajectory, seed=0, camera_noise=False, duration=duration)
        cfg = PipelineConfig()
        run = evaluate_flight(log, est, cfg, trajectory=trajectory)
    finally:
        torch.set_num_threads(old_torch)
        cv2.setNumThreads(old_cv)
    res = run.result
    pairs = len(res.failed)
    ms_pair = res.processing_s / pairs * 1e3
    return dict(
        kind="pipeline", model=DEFAULT_ESTIMATOR, runtime="prgflow fly", threads=1, batch=1,
        pairs_per_s=1e3 / ms_pair, latency_ms=ms_pair, latency_p10_ms=ms_pair, latency_p90_ms=ms_pair, calls=pairs,
        frames_per_s=res.frames_per_s, frames=res.frames, every=cfg.every,
        seconds_per_frame_ms={k: v / res.frames * 1e3 for k, v in res.seconds.items()},
        rmse_m=run.errors.rmse_m, isa="native", machine=machine,
        notes=f"{trajectory} flight{'' if duration is None else f' cut to {duration:g} s'}, seed 0, no camera noise: "
              f"{res.frames_per_s:.0f} input frames/s, RMSE {run.errors.rmse_m:.3f} m",
    )


def benchmark_inputs(n: int, in_channels: int) -> np.ndarray:
    from prgflow.data import frozen_set
    from prgflow.deploy.runner import network_input

    fs = frozen_set("gamma1-clean", n=max(n, 1))
    return network_input(*fs.inputs(grey=in_channels == 1))[:n]


def time_interleaved(fns: dict, warmup: int, repeats: int, round_s: float) -> dict[str, Timing]:
    """Median / p10 / p90 of the time per call (ms) of each callable: ``warmup`` calls, one call to size a round of
    about ``round_s`` seconds, then ``repeats`` rounds, interleaved (round k of every callable before round k + 1 of
    any), so that a host whose speed drifts slows each alike and their ratios stay fair."""
    if repeats < 1 or warmup < 0 or round_s <= 0:
        raise InputError("need repeats >= 1, warmup >= 0 and a positive round time")
    calls = {}
    for key, fn in fns.items():
        for _ in range(warmup):
            fn()
        t0 = time.perf_counter()
        fn()
        calls[key] = max(1, int(round_s / max(time.perf_counter() - t0, 1e-6)))
    rounds: dict[str, list[float]] = {key: [] for key in fns}
    for _ in range(repeats):
        for key, fn in fns.items():
            n = calls[key]
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            rounds[key].append((time.perf_counter() - t0) / n * 1e3)
    out = {}
    for key, r in rounds.items():
        a = np.asarray(r)
        out[key] = Timing(float(np.median(a)), float(np.percentile(a, 10)), float(np.percentile(a, 90)), calls[key] * repeats)
    return out


def run_speed(cfg: SpeedConfig) -> list[dict]:
    """Every model x runtime x threads x batch (+ classical baselines, + ISA rows); one dict per row."""
    from prgflow.estimators.deploy_model import load_model
    from prgflow.deploy.runtimes import RUNTIMES
    from prgflow.deploy.runner import RuntimeConfig
    from prgflow.models import count_flops

    machine = cfg.machine or machine_name()
    cfg.workdir = cfg.workdir or tempfile.mkdtemp(prefix="prgflow-speed-")
    rows: list[dict] = []
    peaks = {t: sgemm_peak_gflops(resolve_threads(t)) for t in cfg.threads}
    ghz = cpu_ghz()
    baselines_before = time_baselines(cfg, machine)  # timed again after the networks (bracket)
    for spec in cfg.models:
        model = load_model(spec)
        flops = count_flops(model.module, model.in_channels)
        x_all = benchmark_inputs(max(cfg.batches), model.in_channels)
        skipped: set[str] = set()
        for t in cfg.threads:
            threads = resolve_threads(t)
            runners = {}
            for rt in cfg.runtimes:
                if rt in skipped:
                    continue
                try:
                    runners[rt] = RUNTIMES.get(rt)(model, RuntimeConfig(threads=threads, workdir=cfg.workdir))
                except DeployError as err:
                    log.warning("skipping %s on %s: %s", spec, rt, err)
                    skipped.add(rt)
            for b in cfg.batches:
                x = x_all[:b]
                # the runtimes of one model, threads and batch in interleaved rounds: their ratios are fair
                timings = time_interleaved({rt: (lambda r=r: r(x)) for rt, r in runners.items()},
                                           cfg.warmup, cfg.repeats, cfg.round_s)
                for rt, runner in runners.items():
                    tm = timings[rt]
                    pps = b / (tm.median_ms * 1e-3)
                    rows.append(dict(
                        kind="deep", model=model.name, weights="trained" if model.pretrained else "random",
                        runtime=rt, threads=threads, batch=b, pairs_per_s=pps,
                        latency_ms=tm.median_ms, latency_p10_ms=tm.p10_ms, latency_p90_ms=tm.p90_ms, calls=tm.calls,
                        gflop_per_pair=flops / 1e9, achieved_gflops=flops * pps / 1e9, sgemm_peak_gflops=peaks[t],
                        peak_fraction=peak_fraction(flops, pps, peaks[t]),
                        nominal_peak_gflops=threads * ghz * FLOP_PER_CYCLE_FP32, isa="native", machine=machine,
                        notes=runner.notes,
                    ))
                    log.info("%s %s t=%d b=%d: %.0f pairs/s", model.name, rt, threads, b, pps)
    rows += bracket(baselines_before, time_baselines(cfg, machine))
    if cfg.isa_settings:
        rows += isa_rows(cfg, machine)
    if cfg.pipeline:
        rows.append(pipeline_row(machine, cfg.pipeline_duration))
    add_orb_ratios(rows)
    return rows


def bracket(before: list[dict], after: list[dict]) -> list[dict]:
    """One row per baseline from its timings before and after the networks: the mean of the two medians (the ratios
    to ORB compare every network with the host as it was across the run), the wider p10-p90 spread, and both
    medians kept (``latency_before_ms``, ``latency_after_ms``) so that drift during the run is visible."""
    rows = []
    for b, a in zip(before, after):
        ms = (b["latency_ms"] + a["latency_ms"]) / 2
        rows.append({**a, "latency_ms": ms, "pairs_per_s": 1e3 / ms, "calls": b["calls"] + a["calls"],
                     "latency_p10_ms": min(b["latency_p10_ms"], a["latency_p10_ms"]),
                     "latency_p90_ms": max(b["latency_p90_ms"], a["latency_p90_ms"]),
                     "latency_before_ms": b["latency_ms"], "latency_after_ms": a["latency_ms"]})
    return rows


def time_baselines(cfg: SpeedConfig, machine: str) -> list[dict]:
    """Classical baselines, one pair per call (they have no batch), OpenCV at each thread count."""
    import cv2

    from prgflow.data import frozen_set
    from prgflow.estimators import one_pair_estimator

    fs = frozen_set("gamma1-clean", n=32)
    rows = []
    for name in cfg.baselines:
        est = one_pair_estimator(name)
        for t in cfg.threads:
            threads = resolve_threads(t)
            cv2.setNumThreads(threads)
            i = [0]

            def one() -> None:
                k = i[0] % len(fs)
                est.estimate(fs.p1[k], fs.p2[k])
                i[0] += 1

            tm = time_call(one, max(2, cfg.warmup // 2), cfg.repeats, cfg.round_s)
            rows.append(dict(kind="classical", model=name, runtime=f"opencv {cv2.__version__}", threads=threads, batch=1,
                             pairs_per_s=1e3 / tm.median_ms, latency_ms=tm.median_ms, latency_p10_ms=tm.p10_ms,
                             latency_p90_ms=tm.p90_ms, calls=tm.calls, isa="native", machine=machine, notes=est.card.algorithm))
    return rows


def isa_rows(cfg: SpeedConfig, machine: str) -> list[dict]:
    """PyTorch fp32, batch 1, 1 thread, under each instruction-set setting (fresh subprocess each)."""
    rows = []
    for setting in cfg.isa_settings:
        if setting not in ISA_SETTINGS:
            raise InputError(f"unknown instruction-set setting {setting!r}; use one of {sorted(ISA_SETTINGS)}")
        env = {**os.environ, **ISA_SETTINGS[setting], "OMP_NUM_THREADS": "1"}
        job = dumps_strict(dict(models=list(cfg.models), warmup=cfg.warmup, repeats=cfg.repeats, round_s=cfg.round_s))
        out = subprocess.run([sys.executable, "-m", "prgflow.deploy.speed", "--isa-worker", job], env=env,
                             capture_output=True, text=True, timeout=1800)
        if out.returncode != 0:
            raise DeployError(f"instruction-set worker ({setting}) failed: {out.stderr.strip()[-500:]}")
        for r in json.loads(out.stdout.strip().splitlines()[-1]):
            rows.append(dict(kind="deep", runtime="torch", threads=1, batch=1, isa=setting, machine=machine,
                             notes=" ".join(f"{k}={v}" for k, v in ISA_SETTINGS[setting].items()) or "no restriction", **r))
    return rows


def _isa_worker(job: dict) -> list[dict]:
    import torch

    from prgflow.estimators.deploy_model import load_model
    from prgflow.deploy.runtimes import RUNTIMES
    from prgflow.deploy.runner import RuntimeConfig

    torch.set_num_threads(1)
    out = []
    for spec in job["models"]:
        model = load_model(spec)
        runner = RUNTIMES.get("torch")(model, RuntimeConfig(threads=1))
        x = benchmark_inputs(1, model.in_channels)
        tm = time_call(lambda: runner(x), job["warmup"], job["repeats"], job["round_s"])
        out.append(dict(model=model.name, weights="trained" if model.pretrained else "random", pairs_per_s=1e3 / tm.median_ms, latency_ms=tm.median_ms,
                        latency_p10_ms=tm.p10_ms, latency_p90_ms=tm.p90_ms, calls=tm.calls,
                        torch_capability=torch.backends.cpu.get_cpu_capability()))
    return out


def shown_name(r: dict) -> str:
    """A row's model as tables show it: ``NAME (random)`` where the network had random weights (speed only)."""
    return f"{r['model']} (random)" if r.get("weights") == "random" else r["model"]


def _row_notes(r: dict) -> str:
    if r.get("kind") == "pipeline":
        return r.get("notes", "")
    if "latency_before_ms" in r:
        return f"{r['latency_before_ms']:.3f} ms before the networks, {r['latency_after_ms']:.3f} after"
    return ""


def _gflops(r: dict) -> str:
    return f"{r['achieved_gflops']:.1f} ({r['sgemm_peak_gflops']:.0f})" if "achieved_gflops" in r else "-"


def _peak_pct(r: dict) -> str:
    pf = r.get("peak_fraction")
    if pf is None and "achieved_gflops" in r and r.get("sgemm_peak_gflops"):
        pf = r["achieved_gflops"] / r["sgemm_peak_gflops"]  # rows of runs before the column existed
    return f"{100 * pf:.1f}" if isinstance(pf, (int, float)) and np.isfinite(pf) else "-"


SPEED_COLUMNS = (
    Col(shown_name, "model"), Col("runtime", "runtime"), Col("isa", "ISA"), Col("threads", "threads"), Col("batch", "batch"),
    Col("pairs_per_s", "pairs/s", ".0f"),
    Col(lambda r: f"{r['x_orb']:.2f}" if isinstance(r.get("x_orb"), (int, float)) else "-", "x ORB"),
    Col(lambda r: f"{r['latency_ms']:.3f} ({r['latency_p10_ms']:.3f}-{r['latency_p90_ms']:.3f})", "latency ms (p10-p90)"),
    Col(_gflops, "GFLOP/s (SGEMM peak)"), Col(_peak_pct, "% peak"),
    Col(_row_notes, "notes"),
)


def rows_to_markdown(rows: list[dict], machine: str) -> str:
    """Batch-1 and batched tables: pairs/s (median) and latency spread, one line per row.

    ``% peak`` = achieved GFLOP/s over the measured SGEMM peak (in brackets); ``x ORB`` = pairs/s over ORB's in
    the same run; a pipeline row gives input frames/s in its notes column."""
    order = {"deep": 0, "classical": 1, "pipeline": 2}
    rows = sorted(rows, key=lambda r: (order.get(r.get("kind"), 3), r["model"], r["batch"], r["threads"], r["runtime"], r["isa"]))
    return "\n".join([f"Machine: {machine}", "", *markdown_lines(rows, SPEED_COLUMNS)]) + "\n"


def rows_to_csv(rows: list[dict]) -> str:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    lines = [",".join(keys)]
    for r in rows:
        lines.append(",".join(_csv_cell(r.get(k, "")) for k in keys))
    return "\n".join(lines) + "\n"


def _csv_cell(v) -> str:
    s = f"{v:.6g}" if isinstance(v, float) else str(v)
    return f'"{s}"' if ("," in s or '"' in s) else s


if __name__ == "__main__" and len(sys.argv) == 3 and sys.argv[1] == "--isa-worker":
    print(dumps_strict(_isa_worker(json.loads(sys.argv[2]))))
