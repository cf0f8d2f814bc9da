"""Robustness benchmark: every estimator on the same pairs, clean, under DA and under camera noise.

One *condition* is a motion range (``gamma1``, ``gamma2``, ``flight``: :data:`prgflow.data.pairs.GAMMAS`),
a perturbation (registry :data:`PERTURBATIONS`) and a severity ``k``:

    clean    the frozen set itself (:func:`prgflow.data.frozen_set`), ``k`` ignored;
    da       the paper's DA (:mod:`prgflow.data.augment`) with every range times ``k``: brightness +-20 k,
             contrast and saturation factors 1 +- 0.5 k, hue +-0.5 k, gamma 1 +- 0.1 k, noise sigma 20 k;
             ``k = 1`` is the frozen ``MOTION-da`` set, ``k = 0`` its clean set, pixel for pixel;
    camera   the flight camera's degradations (:class:`prgflow.simulation.camera.CameraNoise`, every
             amplitude times ``k``) on the grey clean pair: motion blur over the exposure, exposure gain,
             defocus, shot and read noise (:func:`camera_noise_set`).

Every condition of one motion shares the crops and labels of its clean set, so methods, perturbations and
severities differ only by the pixels.  Errors are paper px (:mod:`prgflow.metrics`).  Per method and
condition a row holds the paper's columns (medians), means, the failure rates at ``threshold_px`` per
component and for "either component", the project's failure rate (``E_scale + E_trans > 10`` px or no
estimate), the share of starts inside the Lucas-Kanade basin (:data:`BASIN_PX`) and ms per pair.

Pure orchestration and math: no printing, no files (:mod:`prgflow.cli.bench_robustness` does both).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Callable, Iterable, Iterator

import numpy as np

from prgflow.data.frozen import ALL_SET_NAMES, DEFAULT_N, DEFAULT_SEED, GAMMA_IDS, FrozenSet, frozen_set, parse_set_name
from prgflow.data.pairs import CROP_SIZE
from prgflow.errors import InputError
from prgflow.metrics import COMPONENT_THRESHOLD_PX, accuracy, pair_errors, summarize
from prgflow.registry import Registry
from prgflow.simulation.camera import CameraNoise, degrade

ROBUSTNESS_VERSION = 1  # bump when a perturbation's pixels change: cached rows of other versions are not reused
DEFAULT_BASELINES = ("surf", "orb", "fft", "harris")
MAX_SEVERITY = 1.5  # 0 .. 1.5 x the paper's DA ranges; past 2 the contrast factor 1 - 0.5 k would turn negative
# The convergence basin of the refinement (prgflow.refinement.hybrid's LK: 4 levels, 40/30/20/10 iterations, no
# restarts), measured by measure_basin (`prgflow bench robustness --measure-basin`: the first 80 gamma1-clean
# pairs, starts = truth + r paper px in zoom, random sign, and r in translation, random direction): r = 2, 4, 6,
# 8 -> 100, 100, 98.8, 97.5 % end within 2 px per component; r = 10 -> 92.5 %, 12 -> 85 %, 16 -> 45 %,
# 20 -> 15 %.  Zoom alone is more forgiving than translation (docs/robustness.md).  The basin is the largest r
# with >= 95 % (basin_radius): a start is inside when both components are within 8 paper px.
BASIN_PX = 8.0
BASIN_SUCCESS = 0.95  # the share of starts that must converge for a radius to count as inside
CAMERA_RNG_STREAM = 2  # default_rng([seed, gamma_id, i, 2]); DA draws stream 1 (prgflow.data.frozen)
CROP_UNIT_PX = CROP_SIZE / 2  # one unit of t = 150 px of the crop (and of the patch)


@dataclass(frozen=True)
class Condition:
    """One set of pairs: ``motion`` x ``perturbation`` x ``severity`` (0 for clean)."""

    motion: str
    perturbation: str
    severity: float = 1.0

    def canonical(self) -> "Condition":
        """Severity 0 of any perturbation is the clean set; clean has no severity."""
        if self.perturbation == "clean" or self.severity == 0:
            return Condition(self.motion, "clean", 0.0)
        return self

    @property
    def key(self) -> str:
        return f"{self.motion}-{self.perturbation}@{self.severity:g}"

    @property
    def label(self) -> str:
        """``gamma1-clean``, ``gamma1-da`` (severity 1), ``gamma1-da@0.5``."""
        base = f"{self.motion}-{self.perturbation}"
        return base if self.perturbation == "clean" or self.severity == 1 else f"{base}@{self.severity:g}"


# ---------------------------------------------------------------- perturbations


def camera_noise_at(severity: float, base: CameraNoise = CameraNoise()) -> CameraNoise:
    """The flight camera's degradations with every amplitude times ``severity`` (0 = none, 1 = the flight's)."""
    k = float(severity)
    return replace(
        base,
        read_noise_grey=base.read_noise_grey * k,
        shot_noise_gain=base.shot_noise_gain * k,
        defocus_sigma_px=base.defocus_sigma_px * k,
        exposure_s=base.exposure_s * k,
        exposure_swing=base.exposure_swing * k,
    )


def motion_blur_px(label: np.ndarray, exposure_s: float, rate_hz: float, every: int) -> np.ndarray:
    """Image motion ``(dx, dy)`` in patch px during one exposure, for a pair ``every`` frames apart.

    The pair's translation ``150 t`` px happens over ``every / rate_hz`` s (prgflow fly: 4 frames at 90 Hz);
    the exposure sees the fraction ``exposure_s * rate_hz / every`` of it.  Zoom blur is left out (the
    flight's zoom between frames is below 1 %: GAMMAS["flight"]).
    """
    return np.asarray(label[1:3], float) * CROP_UNIT_PX * exposure_s * rate_hz / every


def motion_blur(img: np.ndarray, shift_px: np.ndarray, samples: int) -> np.ndarray:
    """Mean of ``samples`` copies of ``img`` shifted evenly over ``[-shift / 2, shift / 2]``, as the flight
    simulator averages ``motion_blur_samples`` views over the exposure (:mod:`prgflow.simulation.flight`)."""
    import cv2

    if samples <= 1 or not np.any(shift_px):
        return img
    h, w = img.shape[:2]
    acc = np.zeros_like(img, dtype=np.float32)
    for f in np.linspace(-0.5, 0.5, samples):
        m = np.array([[1.0, 0.0, f * shift_px[0]], [0.0, 1.0, f * shift_px[1]]], np.float32)
        acc += cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    return acc / samples


def degrade_pair(
    g1: np.ndarray, g2: np.ndarray, label: np.ndarray, noise: CameraNoise, rng: np.random.Generator,
    rate_hz: float = 90.0, every: int = 4,
) -> tuple[np.ndarray, np.ndarray]:
    """Grey uint8 ``[H, W]`` pair -> the pair as the flight camera would give it (uint8).

    As in :class:`prgflow.simulation.flight`: one slow exposure drift shared by both frames (a sinusoid's
    value at a random phase) plus per-frame jitter ``N(0, 1/3)``, each times ``exposure_swing``; the same
    motion blur on both frames (the velocity barely changes in 44 ms); then
    :func:`prgflow.simulation.camera.degrade` (defocus, shot and read noise) per frame.
    """
    shift = motion_blur_px(label, noise.exposure_s, rate_hz, every)
    drift = math.sin(rng.uniform(0.0, 2.0 * math.pi))
    out = []
    for g in (g1, g2):
        img = motion_blur(g.astype(np.float32), shift, noise.motion_blur_samples)
        gain = 1.0 + noise.exposure_swing * (drift + rng.normal(0.0, 1.0 / 3))
        out.append(degrade(img, noise, gain, rng))
    return out[0], out[1]


def camera_noise_set(clean: FrozenSet, severity: float, camera_rate_hz: float | None = None, every: int | None = None) -> FrozenSet:
    """The clean set seen through the flight camera at ``severity``: grey, replicated to 3 channels.

    The flight camera is grey, so RGB networks see grey pictures here; grey estimators (every baseline and
    the shipped grey networks) see exactly the degraded grey patch (equal channels convert back losslessly).
    Pair ``i`` draws from ``default_rng([seed, gamma_id, i, 2])``: the same noise on every machine.
    """
    from prgflow.odometry.pipeline import PipelineConfig
    from prgflow.simulation.camera import CameraModel

    rate = CameraModel.rate_hz if camera_rate_hz is None else camera_rate_hz
    every = PipelineConfig.every if every is None else every
    noise = camera_noise_at(severity)
    g1, g2 = clean.inputs(grey=True)
    p1, p2 = np.empty_like(clean.p1), np.empty_like(clean.p2)
    gid = GAMMA_IDS[clean.gamma]
    for i in range(len(clean)):
        rng = np.random.default_rng([clean.seed, gid, i, CAMERA_RNG_STREAM])
        a, b = degrade_pair(g1[i, ..., 0], g2[i, ..., 0], clean.labels[i], noise, rng, rate, every)
        p1[i], p2[i] = a[..., None], b[..., None]
    for a in (p1, p2):
        a.setflags(write=False)
    return replace(clean, name=f"{clean.gamma}-camera", p1=p1, p2=p2)


SetBuilder = Callable[[str, float, int, str, int], FrozenSet]
PERTURBATIONS: Registry[SetBuilder] = Registry("perturbation")


def _build(name: str, n: int, source: str, seed: int, da_strength: float = 1.0) -> FrozenSet:
    # each condition is built once per run: bypass frozen_set's process cache, which would only hold memory
    return frozen_set.__wrapped__(name, n, source, seed, da_strength)


PERTURBATIONS.add("clean", lambda motion, k, n, source, seed: _build(f"{motion}-clean", n, source, seed))
PERTURBATIONS.add("da", lambda motion, k, n, source, seed: _build(f"{motion}-da", n, source, seed, da_strength=k))
PERTURBATIONS.add("camera", lambda motion, k, n, source, seed: camera_noise_set(_build(f"{motion}-clean", n, source, seed), k))


def build_condition(cond: Condition, n: int, source: str = "embedded:test", seed: int = DEFAULT_SEED) -> FrozenSet:
    """The pairs of one condition (see the module docstring)."""
    c = cond.canonical()
    return PERTURBATIONS.get(c.perturbation)(c.motion, c.severity, n, source, seed)


# ---------------------------------------------------------------- arithmetic


def failure_rates(e_scale: np.ndarray, e_trans: np.ndarray, threshold_px: float = COMPONENT_THRESHOLD_PX) -> dict[str, float]:
    """Shares of pairs with ``E_scale > t``, ``E_trans > t`` and either; an infinite error (no estimate) fails."""
    fs, ft = np.asarray(e_scale) > threshold_px, np.asarray(e_trans) > threshold_px
    return {"fail_scale": float(fs.mean()), "fail_trans": float(ft.mean()), "fail_either": float((fs | ft).mean())}


def basin_share(pred: np.ndarray, truth: np.ndarray, basin_px: float = BASIN_PX) -> float:
    """Share of estimates with both ``E_scale`` and ``E_trans`` within ``basin_px`` (no estimate: outside)."""
    e_s, e_t = pair_errors(pred, truth)
    return float(np.mean((e_s <= basin_px) & (e_t <= basin_px)))


def basin_starts(truth: np.ndarray, radius_px: float, rng: np.random.Generator) -> np.ndarray:
    """Starts ``[N, 3]`` exactly ``radius_px`` paper px off ``truth`` in zoom (random sign) and in translation
    (random direction): ``E_scale = E_trans = radius_px`` (:func:`prgflow.metrics.pair_errors`)."""
    from prgflow.metrics import SCALE_PX, TRANS_PX

    n = len(truth)
    sign = rng.choice([-1.0, 1.0], size=n)
    angle = rng.uniform(0.0, 2.0 * np.pi, size=n)
    off = np.stack([sign * radius_px / SCALE_PX, radius_px / TRANS_PX * np.cos(angle), radius_px / TRANS_PX * np.sin(angle)], 1)
    return np.asarray(truth, float) + off


def measure_basin(fs: FrozenSet, radii_px: Iterable[float], threshold_px: float = COMPONENT_THRESHOLD_PX, seed: int = 0) -> list[dict]:
    """Convergence of the refinement's Lucas-Kanade from starts ``r`` paper px off the truth, per radius.

    Returns ``[{"radius_px", "converged"}]``: the share of ``fs``'s pairs whose refinement
    (:func:`prgflow.refinement.lucas_kanade.refine` with :class:`prgflow.refinement.hybrid.HybridConfig`'s
    settings, no restarts) ends within ``threshold_px`` per component.
    """
    from prgflow.refinement.hybrid import HybridConfig
    from prgflow.refinement.lucas_kanade import refine

    lk = HybridConfig().lk
    g1, g2 = fs.inputs(grey=True)
    rng = np.random.default_rng(seed)
    out = []
    for r in radii_px:
        starts = basin_starts(fs.labels, float(r), rng)
        ends = np.stack([refine(g1[k, ..., 0], g2[k, ..., 0], starts[k], lk).h for k in range(len(fs))])
        e_s, e_t = pair_errors(ends, fs.labels)
        out.append({"radius_px": float(r), "converged": float(np.mean((e_s <= threshold_px) & (e_t <= threshold_px)))})
    return out


def basin_radius(curve: list[dict], success: float = BASIN_SUCCESS) -> float:
    """The largest radius of a :func:`measure_basin` curve up to which every radius converged ``>= success``."""
    best = 0.0
    for point in sorted(curve, key=lambda p: p["radius_px"]):
        if point["converged"] < success:
            break
        best = point["radius_px"]
    return best


# ---------------------------------------------------------------- the benchmark


@dataclass(frozen=True)
class RobustnessConfig:
    methods: tuple[str, ...] = DEFAULT_BASELINES
    sets: tuple[str, ...] = ALL_SET_NAMES  # frozen-set names, or MOTION-camera
    severities: tuple[float, ...] = (1.0,)  # applied to every perturbed set
    camera_noise: bool = False  # add MOTION-camera for every motion of ``sets``
    n: int = DEFAULT_N
    source: str = "embedded:test"
    seed: int = DEFAULT_SEED
    threshold_px: float = COMPONENT_THRESHOLD_PX
    basin_px: float = BASIN_PX
    presmooth: bool = True  # trained networks blur noisy pairs first (prgflow.estimators.presmooth)
    denoise: bool = True  # refined estimators align noisy pairs on denoised patches (prgflow.refinement.denoise)

    def fingerprint(self) -> dict:
        """What a cached row depends on besides its method and condition."""
        return {"version": ROBUSTNESS_VERSION, "n": self.n, "source": self.source, "seed": self.seed,
                "threshold_px": self.threshold_px, "basin_px": self.basin_px, "presmooth": self.presmooth,
                "denoise": self.denoise}


def set_names() -> tuple[str, ...]:
    """Every set name the benchmark takes: the frozen sets and ``MOTION-camera``."""
    return ALL_SET_NAMES + tuple(f"{m}-camera" for m in GAMMA_IDS)


def parse_condition_set(name: str) -> tuple[str, str]:
    """``"gamma2-da"`` -> ``("gamma2", "da")``; InputError naming the choices."""
    motion, _, kind = name.partition("-")
    if kind == "camera" and motion in GAMMA_IDS:
        return motion, "camera"
    try:
        motion, da = parse_set_name(name)
    except InputError:
        raise InputError(f"unknown set {name!r}; choose from {', '.join(set_names())}") from None
    return motion, "da" if da else "clean"


def check_severities(values: Iterable[float]) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    bad = [v for v in out if not (math.isfinite(v) and 0.0 <= v <= MAX_SEVERITY)]
    if bad or not out:
        raise InputError(f"severity {bad or 'list is empty'}: each must lie in [0, {MAX_SEVERITY:g}] "
                         f"(times the paper's DA ranges; 1 = the paper's), e.g. --severity 0,0.5,1,1.5")
    return out


def plan(cfg: RobustnessConfig) -> list[Condition]:
    """The conditions of a run, in order, each once (severity 0 of anything is its clean set)."""
    severities = check_severities(cfg.severities)
    parsed = [parse_condition_set(s) for s in cfg.sets]
    if cfg.camera_noise:
        parsed += [(m, "camera") for m in dict.fromkeys(m for m, _ in parsed)]
    out: list[Condition] = []
    for motion, kind in parsed:
        for k in (0.0,) if kind == "clean" else severities:
            c = Condition(motion, kind, k).canonical()
            if c not in out:
                out.append(c)
    return out


def check_methods(methods: Iterable[str], option: str = "--estimators") -> tuple[str, ...]:
    """Build every method once (networks load their weights) so an unknown name fails before any work;
    ``option`` names the flag the names came from in the error."""
    from prgflow.errors import CheckpointError, RegistryError
    from prgflow.estimators import one_pair_estimator

    out = tuple(dict.fromkeys(m.strip() for m in methods if m.strip()))
    for m in out:
        try:
            one_pair_estimator(m)
        except (RegistryError, CheckpointError) as err:
            raise InputError(f"{option}: {err}; a method is a classical baseline, a shipped network (see prgflow "
                             "models), a checkpoint path, or any of them + '+lk'") from None
    return out


Predictor = Callable[[str, FrozenSet], tuple[np.ndarray, float, float]]


def predict_frozen(method: str, fs: FrozenSet, presmooth: bool = True, denoise: bool = True) -> tuple[np.ndarray, float, float]:
    """Predictions ``[N, 3]``, CPU and wall ms per pair of one method, one thread, one pair a call
    (:func:`prgflow.evaluation.evaluate.predict`: networks and ``NAME+lk`` included).  Each method gets the
    set's own pixels (RGB, or grey under camera noise) by its kind's rule: the classical methods convert
    them to luma, the networks get the set's luma, a refinement aligns on max(R, G, B).  ``presmooth``:
    :func:`~prgflow.estimators.create_estimator`'s; ``denoise=False``: a refined method aligns every pair as given
    (:class:`~prgflow.refinement.HybridConfig` ``denoise=None``)."""
    from prgflow.estimators import create_estimator
    from prgflow.evaluation.evaluate import predict
    from prgflow.refinement import HybridConfig

    refine_config = None if denoise else HybridConfig(denoise=None)
    p = predict(create_estimator(method, presmooth=presmooth, refine_config=refine_config), fs, one_pair_per_call=True)
    return p.h, p.ms_per_pair, p.ms_wall_per_pair


def inner_of(method: str) -> str | None:
    """The estimator whose start a refined method refines (``X+lk`` -> ``X``), else None."""
    from prgflow.refinement.hybrid import REFINE_SUFFIX

    return method[: -len(REFINE_SUFFIX)] if method.endswith(REFINE_SUFFIX) else None


def method_row(method: str, cond: Condition, fs: FrozenSet, pred: np.ndarray, start: np.ndarray,
               ms: float, ms_wall: float, cfg: RobustnessConfig) -> dict:
    """One row of the benchmark (see the module docstring); ``start``: the predictions the basin share is of."""
    s = summarize(pred, fs.labels)  # the project's failure rate: E_scale + E_trans > 10 px or no estimate
    ident = summarize(np.zeros_like(fs.labels), fs.labels)
    e_s, e_t = pair_errors(pred, fs.labels)
    return {
        "key": f"{method}|{cond.key}", "method": method, "set": cond.label, "motion": cond.motion,
        "perturbation": cond.perturbation, "severity": cond.severity,
        **s.as_dict(), "failure_rate_sum_10px": s.failure_rate,
        **failure_rates(e_s, e_t, cfg.threshold_px), "component_threshold_px": cfg.threshold_px,
        "accuracy": accuracy(s.e_scale, s.e_trans, ident.e_scale, ident.e_trans),
        "basin_share": basin_share(start, fs.labels, cfg.basin_px), "basin_of": inner_of(method) or method,
        "basin_px": cfg.basin_px, "ms_per_pair": ms, "ms_wall_per_pair": ms_wall,
    }


def _inners_first(methods: Iterable[str]) -> list[str]:
    return sorted(methods, key=lambda m: inner_of(m) is not None)


def jobs(cfg: RobustnessConfig) -> list[tuple[Condition, str]]:
    """Every (condition, method) of a run, in table order."""
    return [(c, m) for c in plan(cfg) for m in cfg.methods]


def run_robustness(
    cfg: RobustnessConfig,
    predict: Predictor | None = None,
    cached: dict[str, dict] | None = None,
    on_row: Callable[[dict], None] = lambda row: None,
    progress: Callable[..., Iterator] = lambda it, **kw: iter(it),
) -> list[dict]:
    """Rows for every job of ``cfg`` (:func:`jobs` order); rows in ``cached`` (by ``key``) are reused.

    ``on_row`` sees each new row as soon as it exists (to save progress); ``progress`` wraps the loop over
    the jobs still to do (a progress bar); ``predict`` defaults to :func:`predict_frozen` with ``cfg.presmooth``.  A ``NAME+lk`` row's basin share is of ``NAME``'s predictions on
    the same pairs (run once more if ``NAME`` is not itself a method of the run).
    """
    if cfg.n <= 0:
        raise InputError(f"--n must be positive, got {cfg.n}")
    if predict is None:
        predict = lambda method, fs: predict_frozen(method, fs, cfg.presmooth, cfg.denoise)  # noqa: E731
    cached = dict(cached or {})
    todo = [(c, m) for c, ms in _by_condition(jobs(cfg)) for m in _inners_first(ms) if f"{m}|{c.key}" not in cached]
    fs, preds, current = None, {}, None
    for cond, method in progress(todo, total=len(todo), desc="robustness", unit="run"):
        if cond != current:
            fs, preds, current = build_condition(cond, cfg.n, cfg.source, cfg.seed), {}, cond
        pred, ms, ms_wall = predict(method, fs)
        preds[method] = pred
        inner = inner_of(method)
        if inner is not None and inner not in preds:
            preds[inner] = predict(inner, fs)[0]
        row = method_row(method, cond, fs, pred, preds[inner or method], ms, ms_wall, cfg)
        cached[row["key"]] = row
        on_row(row)
    return [cached[f"{m}|{c.key}"] for c, m in jobs(cfg)]


def _by_condition(items: list[tuple[Condition, str]]) -> list[tuple[Condition, list[str]]]:
    groups: dict[Condition, list[str]] = {}
    for c, m in items:
        groups.setdefault(c, []).append(m)
    return list(groups.items())


@dataclass(frozen=True)
class Curve:
    """Failure rate (either component) against severity for one method, motion and perturbation."""

    method: str
    motion: str
    perturbation: str
    severity: tuple[float, ...] = field(default_factory=tuple)
    fail_either: tuple[float, ...] = field(default_factory=tuple)

    def as_dict(self) -> dict:
        return asdict(self)


def curves(rows: list[dict]) -> list[Curve]:
    """One curve per (method, motion, perturbation other than clean); its clean row is the point at 0."""
    clean = {(r["method"], r["motion"]): r for r in rows if r["perturbation"] == "clean"}
    groups: dict[tuple[str, str, str], list[tuple[float, float]]] = {}
    for r in rows:
        if r["perturbation"] != "clean":
            groups.setdefault((r["method"], r["motion"], r["perturbation"]), []).append((r["severity"], r["fail_either"]))
    out = []
    for (method, motion, kind), points in groups.items():
        if (method, motion) in clean:
            points.append((0.0, clean[(method, motion)]["fail_either"]))
        points.sort()
        out.append(Curve(method, motion, kind, tuple(p[0] for p in points), tuple(p[1] for p in points)))
    return out
