"""Fly the odometry over simulated (or recorded) flights and evaluate every run: the rows of the paper's Table "TrajEval".

The library behind ``prgflow fly``: :func:`fly` takes a :class:`FlyConfig` and
returns a :class:`FlyResult` (no printing, no files; :mod:`prgflow.cli.fly`
turns the result into tables, TUM files and plots).

Conventions:

- Fail fast: :func:`check_config` and :func:`resolve_estimators` run before the
  first flight is simulated or read, so a bad option or estimator name costs
  nothing.  :func:`fly` runs both itself (the second unless it is handed the
  estimators).
- Order: flights (trajectory, then camera noise off/on), then estimators in the
  given order, then fusions in the given order; ``on_run(run, row)`` is called
  as each run finishes, so a caller can show or save it before the next starts.
- Rows are :meth:`FlightRun.row` plus ``fusion`` (and, for a fused run, what the
  filter did with the flow: ``fusion_used/rejected/skipped/resets``); a fused
  run's estimator name carries ``+FUSION`` (``oracle+eskf``).
- Threads: ``threads`` is each ONNX Runtime session's; PyTorch's process-wide
  count is set to it for the flights, and only where an estimator already
  loaded PyTorch (this module never imports it: the default estimator runs
  without it).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from prgflow.errors import InputError
from prgflow.flightlog import FlightLog
from prgflow.logpolicy import LogPolicy
from prgflow.odometry.derotate import PatchGeometry
from prgflow.odometry.flights import FlightRun, evaluate_flight
from prgflow.odometry.flow_estimators import DEFAULT_ESTIMATOR, FlowEstimator, build_flow_estimator
from prgflow.odometry.fusion import FusionConfig
from prgflow.odometry.pipeline import PipelineConfig

# the paper's five simulated shapes (Table "TrajEval")
TRAJECTORIES = ("circle", "moon", "line", "figure8", "square")
# the estimator that needs the flight itself (its ground truth), so it is built per flight
PER_FLIGHT_ESTIMATORS = frozenset({"oracle"})

# name -> the estimator, or None for one built per flight (PER_FLIGHT_ESTIMATORS)
Estimators = dict[str, FlowEstimator | None]
OnRun = Callable[[FlightRun, dict], None]


@dataclass(frozen=True)
class FlyConfig:
    """What to fly and how; the defaults are ``prgflow fly``'s."""

    trajectories: tuple[str, ...] = ("circle",)  # simulated shapes (TRAJECTORIES); ignored when ``log`` is given
    log: str | None = None  # a EuRoC/ASL folder to read instead of simulating (its name is the row's trajectory)
    estimators: tuple[str, ...] = (DEFAULT_ESTIMATOR,)  # flow estimator names (build_flow_estimator)
    every: int = 4  # frames between estimates (the paper's 4)
    alignment: str = "posyaw"  # trajectory alignment (prgflow.trajectory.align.ALIGNERS)
    camera_noise: tuple[bool, ...] = (False,)  # each simulated flight once per value: (False, True) gives both
    threads: int = 1  # threads of the network (see the module docstring)
    seed: int = 0  # seed of the simulated flights
    duration: float | None = None  # cut simulated flights to this many seconds (None: the whole shape)
    z_source: str = "auto"  # vertical position from the zoom or the altimeter (prgflow.odometry.pipeline.Z_SOURCES)
    refine_passes: int = 2  # attitude passes with the flow's acceleration removed (0: plain Madgwick)
    downscale: int = 2  # network patch = centre (128 * downscale) px of the frame, downscaled
    fusions: tuple[str, ...] = ("none",)  # "none": dead-reckoning (paper); "eskf": the Kalman filter; one run each
    fusion_config: FusionConfig = field(default_factory=FusionConfig)  # the eskf's noise model
    policy: LogPolicy = field(default_factory=LogPolicy)  # what a damaged log gets (prgflow.logpolicy)

    def pipeline_config(self, fusion: str = "none") -> PipelineConfig:
        """The odometry pipeline's configuration of one run with ``fusion``."""
        return PipelineConfig(every=self.every, z_source=self.z_source, refine_passes=self.refine_passes,
                              geometry=PatchGeometry(downscale=self.downscale), fusion=fusion,
                              fusion_config=self.fusion_config, policy=self.policy)


@dataclass
class FlyResult:
    runs: list[FlightRun]  # in the order of the module docstring
    rows: list[dict]  # one per run, the same order (see the module docstring)


def check_config(config: FlyConfig) -> None:
    """The option values every flight needs, checked before the first flight (a late failure loses the table)."""
    if config.refine_passes < 0:
        raise InputError(f"--refine-passes must be >= 0, got {config.refine_passes}")
    if config.duration is not None and not config.log:
        _check_duration(config.duration, config.trajectories, config.seed)
    for fusion in config.fusions:  # the pipeline's own checks (every, downscale, z_source, fusion)
        config.pipeline_config(fusion)


def _check_duration(duration: float, trajectories: tuple[str, ...], seed: int) -> None:
    from prgflow.simulation import make_trajectory

    for trajectory in trajectories:
        full = make_trajectory(trajectory, seed=seed).duration
        if not 0 < duration <= full + 1e-9:
            raise InputError(f"--duration must lie in (0, {full:.2f}] s for trajectory {trajectory!r}, got {duration}")


def resolve_estimators(names: tuple[str, ...], threads: int) -> Estimators:
    """Every named estimator built once (an unknown name fails here, listing the known ones); None = per flight."""
    return {name: None if name in PER_FLIGHT_ESTIMATORS else build_flow_estimator(name, None, threads) for name in names}


def iter_flights(config: FlyConfig) -> Iterator[tuple[str, bool, FlightLog]]:
    """``(trajectory name, camera noise, log)`` of each flight, simulated (or read) as it is asked for."""
    if config.log:
        from prgflow.simulation import read_euroc

        yield os.path.basename(os.path.normpath(config.log)), False, read_euroc(config.log, config.policy)
        return
    from prgflow.simulation import simulate_flight

    for trajectory in config.trajectories:
        for noise in config.camera_noise:
            yield trajectory, noise, simulate_flight(trajectory, seed=config.seed, camera_noise=noise,
                                                     duration=config.duration)


def fusion_row(run: FlightRun, fusion: str) -> dict:
    """The run's table row (:meth:`FlightRun.row`), with the fusion and, for a fused run, what the filter did."""
    row = {**run.row(), "fusion": fusion}
    if run.result.fusion is not None:  # what the filter did with the pairs
        f = run.result.fusion
        row.update(fusion_used=int(f.vis_used.sum()), fusion_rejected=int(f.vis_rejected.sum()),
                   fusion_skipped=int(f.vis_skipped.sum()), fusion_resets=f.resets)
    return row


def fly(config: FlyConfig, on_run: OnRun | None = None, estimators: Estimators | None = None) -> FlyResult:
    """Every flight x estimator x fusion of ``config``, evaluated against the ground truth.

    ``on_run(run, row)`` is called after each run.  ``estimators``: from :func:`resolve_estimators`, for a
    caller that resolved them earlier (to fail fast before its own set-up); None resolves them here.
    """
    check_config(config)
    if estimators is None:
        estimators = resolve_estimators(config.estimators, config.threads)
    result = FlyResult(runs=[], rows=[])
    with torch_threads(config.threads):
        for trajectory, noise, log in iter_flights(config):
            for name in config.estimators:
                estimator = estimators[name] or build_flow_estimator(name, log, config.threads)
                for fusion in config.fusions:
                    run = _fly_one(config, log, estimator, fusion, trajectory, noise)
                    result.runs.append(run)
                    result.rows.append(fusion_row(run, fusion))
                    if on_run is not None:
                        on_run(run, result.rows[-1])
    return result


def _fly_one(config: FlyConfig, log: FlightLog, estimator: FlowEstimator, fusion: str, trajectory: str,
             noise: bool) -> FlightRun:
    run = evaluate_flight(log, estimator, config.pipeline_config(fusion), config.alignment,
                          trajectory=trajectory, camera_noise=noise)
    if fusion != "none":
        run = dataclasses.replace(run, estimator=f"{run.estimator}+{fusion}")
    return run


@contextlib.contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """PyTorch's process-wide threads set to ``threads`` (at least 1) inside, where PyTorch is already loaded.

    1 by default: extra threads lose more to contention than they gain at batch 1.  Never imports PyTorch;
    the count it found is restored afterwards.
    """
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(max(1, threads))
    try:
        yield
    finally:
        torch.set_num_threads(before)
