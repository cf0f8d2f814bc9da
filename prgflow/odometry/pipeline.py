"""The odometry pipeline: FlightLog -> attitude -> de-rotated patches -> flow
estimator every ``every`` frames -> metric displacement -> dead-reckoning.

PRGFlow Sec. V: "attitude from a Madgwick filter ... is used to remove rotation
between consecutive frames", "pixel velocities ... scaled ... using the focal
length and the depth (adjusted altitude)", "dead-reckoning on the velocities".

Convention: see :mod:`prgflow.flightlog` (world z up, ``W_q_B``, OpenCV
camera, range along body -z).  The estimated trajectory starts at
``(0, 0, h0)`` (``h0`` the first gated body height) in the filter's world
frame, whose yaw differs from the log's by a constant: evaluate with
position + yaw alignment.  Frame pairs are ``(0, n), (n, 2n), ...``, so every
used frame is loaded and downscaled once.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from prgflow.errors import ConfigError, DataError, InputError, PRGFlowError
from prgflow.flightlog import FlightLog
from prgflow.logpolicy import LogPolicy, apply_policy, count_issue, hint, merge_issues, source_of
from prgflow.odometry.altimeter import AltimeterConfig, altitude_at, gate_ranges
from prgflow.odometry.deadreckon import body_displacements, hold_failures, integrate
from prgflow.odometry.derotate import (
    PatchGeometry,
    camera_rotation,
    derotated_patch_maps,
    extract_patch,
    pyramid,
    relative_rotation,
)
from prgflow.odometry.derotate import PatchPair
from prgflow.odometry.flow_estimators import FlowEstimator
from prgflow.odometry.fusion import FUSIONS, FusionConfig, FusionResult, eskf_fuse
from prgflow.odometry.madgwick import MadgwickConfig, madgwick_batch
from prgflow.odometry.quaternion import matrix_to_quat, quat_slerp, quat_to_matrix
from prgflow.odometry.refine import gravity_only_accel, linear_acceleration, rederotate_warps
from prgflow.refinement.confidence import confidence_from_zncc, load_calibration
from prgflow.refinement.hybrid import RefinedEstimator
from prgflow.refinement.lucas_kanade import alignment_score
from prgflow.odometry.velocity import depth_along_axis, displacement_from_warp

log_ = logging.getLogger(__name__)

Z_SOURCES = ("auto", "flow", "altimeter")


@dataclass(frozen=True)
class PipelineConfig:
    every: int = 4  # frames between network calls (paper: four)
    geometry: PatchGeometry = field(default_factory=PatchGeometry)
    madgwick: MadgwickConfig = field(default_factory=MadgwickConfig)
    altimeter: AltimeterConfig = field(default_factory=AltimeterConfig)
    derotate: bool = True
    # "flow": integrate the zoom (paper); "altimeter": body height from the gated range;
    # "auto": the altimeter (as the paper and PX4Flow scale by it); the estimated zoom
    # carries the height only across altimeter gaps.  "flow" integrates the zoom instead.
    z_source: str = "auto"
    batch: int = 1  # pairs per estimator call (1 = streaming, what a drone does)
    refine_passes: int = 2  # attitude passes with the flow's linear acceleration removed (refine.py); 0 = plain Madgwick
    confidence: bool = True  # score every pair (ZNCC of the aligned patches, calibrated: prgflow.refinement.confidence)
    fusion: str = "none"  # "none": dead-reckoning (paper); "eskf": IMU + flow + altimeter Kalman filter (fusion.py)
    fusion_config: FusionConfig = field(default_factory=FusionConfig)
    # damaged logs: refuse (default) or repair, per sensor (prgflow.logpolicy)
    policy: LogPolicy = field(default_factory=LogPolicy)

    def __post_init__(self) -> None:
        if self.every < 1:
            raise ConfigError(f"every (--every) must be >= 1 frame, got {self.every}")
        if self.batch < 1:
            raise ConfigError(f"batch must be >= 1, got {self.batch}")
        if self.z_source not in Z_SOURCES:
            raise ConfigError(f"z_source must be one of {Z_SOURCES}, got {self.z_source!r}")
        if self.fusion not in FUSIONS:
            raise ConfigError(f"fusion must be one of {FUSIONS}, got {self.fusion!r}")


@dataclass
class OdometryResult:
    t: np.ndarray  # [N] s, times of the used frames
    pos: np.ndarray  # [N, 3] estimated body positions (filter world frame)
    quat: np.ndarray  # [N, 4] W_q_B from the attitude filter
    vel: np.ndarray  # [N - 1, 3] world velocity over each pair, m/s
    warps: np.ndarray  # [N - 1, 3] estimator outputs (label units), NaN = no estimate
    depth: np.ndarray  # [N - 1] depth along the optical axis at each pair's second frame, m
    altitude_known: np.ndarray  # [N - 1] bool: depth from the gated altimeter (else propagated by the zoom)
    failed: np.ndarray  # [N - 1] bool: estimator gave no estimate (velocity held)
    frames: int  # input frames covered
    seconds: dict[str, float]  # wall time per stage ("attitude", "patches", "estimator", "rest", "load")
    # [N - 1] per-pair quality in [0, 1] (1 = trust fully, 0 = no estimate / reject); None = not computed
    confidence: np.ndarray | None = None
    fusion: FusionResult | None = None  # the ESKF's covariances and gate decisions (fusion="eskf"), else None
    # {sensor: {what: count}}: samples / frames the sensor policy dropped, bridged or held (prgflow.logpolicy)
    issues: dict = field(default_factory=dict)

    @property
    def processing_s(self) -> float:
        return sum(v for k, v in self.seconds.items() if k != "load")

    @property
    def frames_per_s(self) -> float:
        """Input frames processed per second of pipeline time (frame loading/rendering excluded)."""
        return self.frames / self.processing_s if self.processing_s > 0 else float("inf")


def run_odometry(log: FlightLog, estimator: FlowEstimator, config: PipelineConfig = PipelineConfig()) -> OdometryResult:
    """Run the pipeline on ``log``; damaged sensor data is refused or repaired per ``config.policy`` first.

    Everything the policy can refuse is checked before the estimator runs
    (a frame that fails to decode mid-run is the exception).  An estimator
    built from the log (the oracle) must see the same frames: build it from
    ``apply_policy(log, config.policy)`` when that repairs the log.
    """
    log = apply_policy(log, config.policy)
    log.validate()
    if log.range_t.size == 0:
        raise InputError(f"{log.name}: the odometry needs a range sensor (sonar) to scale the flow; the log has none")
    sec = {"attitude": 0.0, "patches": 0.0, "estimator": 0.0, "rest": 0.0, "load": 0.0}
    idx = np.arange(0, len(log), config.every)
    if len(idx) < 2:
        raise InputError(f"{log.name}: {len(log)} frames give no pair with every={config.every}")
    t_f = log.cam_t[idx]
    issues: dict = {}
    rng, known, measured = _altitude_at_frames(log, t_f, config, issues)

    t0 = time.perf_counter()
    q_imu = madgwick_batch(log.imu_t, log.gyro, log.accel, log.mag, config.madgwick)
    W_R_B, W_R_C = _attitude_at(t_f, log, q_imu)
    sec["attitude"] += time.perf_counter() - t0

    R_rel0 = _relative_rotations(W_R_C, config.derotate)
    warps0, zncc = _estimate_warps(log, estimator, idx, R_rel0, config, sec, issues)
    confidence = confidence_from_zncc(zncc, load_calibration()) if config.confidence else None

    t0 = time.perf_counter()
    warps = warps0
    z_source = config.z_source
    if z_source == "auto":
        z_source = "altimeter"
    track = _dead_reckon(log, t_f, warps, W_R_B, W_R_C, rng, known, config, z_source)
    sec["rest"] += time.perf_counter() - t0
    for _ in range(config.refine_passes):
        t0 = time.perf_counter()
        t_mid = 0.5 * (t_f[1:] + t_f[:-1])
        a_W = linear_acceleration(t_mid, track[1], log.imu_t)
        accel = gravity_only_accel(log.accel, quat_to_matrix(q_imu), a_W)
        q_imu = madgwick_batch(log.imu_t, log.gyro, accel, log.mag, config.madgwick)
        W_R_B, W_R_C = _attitude_at(t_f, log, q_imu)
        sec["attitude"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        if config.derotate:
            warps = rederotate_warps(warps0, np.asarray(log.K, float), config.geometry, R_rel0, _relative_rotations(W_R_C, True))
        track = _dead_reckon(log, t_f, warps, W_R_B, W_R_C, rng, known, config, z_source)
        sec["rest"] += time.perf_counter() - t0
    pos, vel, depth, failed = track
    n_fail = int(failed.sum())
    if n_fail:
        log_.warning("%s: %s gave no estimate for %d of %d pairs (velocity held)", log.name, estimator.name, n_fail, len(failed))
    result = OdometryResult(
        t=t_f, pos=pos, quat=matrix_to_quat(W_R_B), vel=vel, warps=warps, depth=depth[1:],
        altitude_known=measured[1:], failed=failed, frames=int(idx[-1]) + 1, seconds=sec,
        confidence=None if confidence is None else np.where(failed, 0.0, confidence),
        issues=merge_issues(log.issues, issues),
    )
    if config.fusion == "eskf":  # replaces pos/vel by the filter's; same times, frame and start
        result = _fuse_odometry(result, log.imu_t, log.accel, quat_to_matrix(q_imu), rng, known, config.fusion_config, z_source)
    return result


def _altitude_at_frames(
    log: FlightLog, t_f: np.ndarray, config: PipelineConfig, issues: dict
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gated range at the used frames, frames without one refused or filled per ``config.policy.range``.

    Returns ``(range [N], known [N], measured [N])``: ``measured`` marks frames
    with a valid reading within ``max_hold_s``; ``known`` also the frames the
    ``hold`` policy gave the last valid height (``skip`` leaves them unknown:
    the estimated zoom carries the depth and the flow the height).
    """
    rng, measured = altitude_at(t_f, log.range_t, log.range_m, config.altimeter)
    src = source_of(log, "range")
    if not measured.any():
        raise InputError(f"{src}: no valid altimeter reading at any frame; check the range sensor (gating: {config.altimeter})")
    if measured.all():
        return rng, measured, measured
    missing = ~measured
    policy = config.policy.range
    if policy == "refuse":
        a, b = _longest_run(missing)
        valid_t = np.asarray(log.range_t)[gate_ranges(log.range_t, log.range_m, config.altimeter)]
        ends = f"; its valid readings end at {valid_t[-1]:.3f} s" if t_f[b] > valid_t[-1] else ""
        raise InputError(
            f"{src}: {int(missing.sum())} of {len(t_f)} used frames have no valid range reading within "
            f"{config.altimeter.max_hold_s:g} s (the longest stretch {t_f[a]:.3f}-{t_f[b]:.3f} s{ends}); check the sonar, "
            f"or pass {hint('range', 'hold')} to keep the last height or {hint('range', 'skip')} to let the flow carry it"
        )
    if policy == "skip":
        count_issue(issues, "range", "frames_unmeasured", int(missing.sum()))
        return rng, measured, measured
    count_issue(issues, "range", "frames_held", int(missing.sum()))
    held = rng.copy()
    last = rng[int(np.argmax(measured))]  # before the first reading: the first one
    for k in range(len(held)):
        if measured[k]:
            last = held[k]
        else:
            held[k] = last
    return held, np.ones_like(measured), measured


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    """First and last index of the longest run of True in ``mask`` (which has one)."""
    best, start = (0, -1), None
    for k, v in enumerate(list(mask) + [False]):
        if v and start is None:
            start = k
        elif not v and start is not None:
            if k - 1 - start > best[1] - best[0]:
                best = (start, k - 1)
            start = None
    return best


def _attitude_at(t_f: np.ndarray, log: FlightLog, q_imu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    W_R_B = quat_to_matrix(quat_slerp(t_f, log.imu_t, q_imu))
    return W_R_B, camera_rotation(W_R_B, log.B_T_C)


def _relative_rotations(W_R_C: np.ndarray, derotate: bool) -> np.ndarray:
    if not derotate:
        return np.tile(np.eye(3), (len(W_R_C) - 1, 1, 1))
    return relative_rotation(W_R_C[:-1], W_R_C[1:])


def _load_frame(log: FlightLog, i: int, policy: LogPolicy, issues: dict) -> np.ndarray | None:
    """Frame ``i`` as grey ``[h, w]``; a frame that fails to load or has another size is refused or skipped (None)."""
    try:
        frame = log.load_frame(i)
        w, h = log.image_size
        shape = np.shape(frame)
        if len(shape) != 2 or shape != (h, w):
            raise DataError(f"frame {i} of {log.name} is {'x'.join(str(n) for n in shape[::-1])} px, the camera's are {w}x{h}")
        return frame
    except (PRGFlowError, OSError) as err:
        if policy.frame == "refuse":
            raise DataError(f"{err} (frame {i}, t={log.cam_t[i]:.6f} s); pass {hint('frame', 'skip')} to leave bad frames out") from None
        log_.warning("%s: frame %d skipped: %s", log.name, i, err)
        count_issue(issues, "frame", "frames_skipped", 1)
        return None


def _estimate_warps(
    log: FlightLog, estimator: FlowEstimator, idx: np.ndarray, R_rel: np.ndarray, config: PipelineConfig, sec: dict,
    issues: dict,
) -> tuple[np.ndarray, np.ndarray]:
    """Cut the de-rotated patch pairs frame by frame and run the estimator on them (streamed in ``batch``es).

    Returns the warps ``[P, 3]`` and the ZNCC of each pair's patches aligned by
    its warp ``[P]`` (NaN = no estimate; the raw score behind the confidence).
    A frame skipped by the frame policy leaves both its pairs without an estimate.
    """
    K = np.asarray(log.K, float)
    geom = config.geometry
    warps = np.full((len(idx) - 1, 3), np.nan)
    zncc = np.full(len(idx) - 1, np.nan)
    pending: list[PatchPair] = []
    pending_j: list[int] = []  # pair index of each pending pair

    refined = _refined_of(estimator)

    def flush() -> None:
        t = time.perf_counter()
        if refined is not None:  # the refinement already scored its own alignment: the same ZNCC, not computed twice
            res = refined.estimate_with_score(np.stack([p.p1 for p in pending])[..., None],
                                              np.stack([p.p2 for p in pending])[..., None])
            warps[pending_j] = res.h
            if config.confidence:
                zncc[pending_j] = res.zncc
            sec["estimator"] += time.perf_counter() - t
        else:
            warps[pending_j] = estimator.estimate_pairs(pending)
            sec["estimator"] += time.perf_counter() - t
            if config.confidence:
                t = time.perf_counter()
                for j, pair in zip(pending_j, pending):
                    zncc[j] = alignment_score(pair.p1, pair.p2, warps[j])[0]
                sec["rest"] += time.perf_counter() - t
        pending.clear()
        pending_j.clear()

    def levels(i: int) -> list | None:
        t = time.perf_counter()
        frame = _load_frame(log, int(i), config.policy, issues)
        sec["load"] += time.perf_counter() - t
        if frame is None:
            return None
        t = time.perf_counter()
        out = pyramid(frame, geom.levels)
        sec["patches"] += time.perf_counter() - t
        return out

    level_prev = levels(idx[0])
    for j in range(len(idx) - 1):
        level_next = levels(idx[j + 1])
        if level_prev is not None and level_next is not None:
            t = time.perf_counter()
            M1, M2 = derotated_patch_maps(K, R_rel[j], geom)
            p1, p2 = extract_patch(level_prev, M1, geom), extract_patch(level_next, M2, geom)
            pending.append(PatchPair(p1, p2, int(idx[j]), int(idx[j + 1]), M1, M2, geom))
            pending_j.append(j)
            sec["patches"] += time.perf_counter() - t
        level_prev = level_next
        if len(pending) == config.batch:
            flush()
    if pending:
        flush()
    return warps, zncc


def _refined_of(estimator: FlowEstimator) -> RefinedEstimator | None:
    """The :class:`RefinedEstimator` behind a flow estimator that only adapts it to patch pairs, else None.

    Its ``estimate_with_score`` returns the labels with the ZNCC of the patches aligned by each (the score of
    :func:`alignment_score` on the same pre-smoothed patches), so the pipeline's confidence reuses it.
    """
    inner = getattr(estimator, "inner", None)
    if isinstance(inner, RefinedEstimator) and getattr(estimator, "batched", False):
        return inner
    return None


def _dead_reckon(
    log: FlightLog, t_f: np.ndarray, warps: np.ndarray, W_R_B: np.ndarray, W_R_C: np.ndarray,
    rng: np.ndarray, known: np.ndarray, config: PipelineConfig, z_source: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Warps -> ``(positions [N, 3], velocities [N-1, 3], depths [N], failed [N-1])``."""
    B_t_C = np.asarray(log.B_T_C, float)[:3, 3]
    z_meas = np.full(len(t_f), np.nan)
    z_meas[known] = depth_along_axis(rng[known], W_R_B[known], W_R_C[known], B_t_C)
    depth = _depths(z_meas, warps[:, 0])
    d_C = displacement_from_warp(warps, np.asarray(log.K, float), depth[1:], config.geometry.downscale)
    dt = np.diff(t_f)
    d_B, failed = hold_failures(body_displacements(d_C, W_R_C[1:], W_R_B[:-1], W_R_B[1:], B_t_C), dt)
    first = int(np.argmax(known))
    pos = integrate(d_B, np.array([0.0, 0.0, rng[first] * W_R_B[first, 2, 2]]))
    if z_source == "altimeter":
        pos[known, 2] = rng[known] * W_R_B[known, 2, 2]
        for k in np.flatnonzero(~known[1:]) + 1:  # an altimeter gap: the flow carries the last height on
            pos[k, 2] = pos[k - 1, 2] + d_B[k - 1, 2]
    return pos, d_B / dt[:, None], depth, failed


def _depths(measured: np.ndarray, zoom: np.ndarray) -> np.ndarray:
    """Measured depths where known; elsewhere propagated by the estimated zoom, ``Z1 = Z0 / (1 + s)``."""
    depth = measured.copy()
    first = int(np.argmax(np.isfinite(measured)))
    depth[:first] = measured[first]  # before the first reading: assume it held
    for k in range(first + 1, len(depth)):
        if not np.isfinite(depth[k]):
            s = zoom[k - 1]
            depth[k] = depth[k - 1] / (1 + s) if np.isfinite(s) and s > -0.5 else depth[k - 1]
    return depth


def _fuse_odometry(
    result: OdometryResult, imu_t: np.ndarray, accel_B: np.ndarray, W_R_B_imu: np.ndarray, range_m: np.ndarray,
    range_known: np.ndarray, config: FusionConfig = FusionConfig(), z_source: str = "altimeter",
) -> OdometryResult:
    """An :class:`OdometryResult` with ``pos`` and ``vel``
    replaced by the ESKF's (same frame times, world frame and start point) and
    ``fusion`` set to the :class:`FusionResult`.

    ``range_m`` / ``range_known``: ``[N]`` gated range at the frame times and its
    validity (:func:`prgflow.odometry.altimeter.altitude_at`); the height is
    ``range * (W_R_B)_zz`` with the frame attitude of ``result.quat``.  The
    pair confidence is ``result.confidence`` (None: 1, and 0 for failed pairs).
    ``z_source`` as the pipeline's: ``"auto"``/``"altimeter"`` use a pair's
    vertical displacement (the zoom) only where the altimeter is unknown at either
    end (as the dead-reckoning does), ``"flow"`` always, beside the altimeter.
    """
    t0 = time.perf_counter()
    dt = np.diff(result.t)
    confidence = getattr(result, "confidence", None)  # per-pair quality, when the pipeline scores pairs
    conf = np.ones(len(dt)) if confidence is None else np.asarray(confidence, float).copy()
    conf[np.asarray(result.failed, bool)] = 0.0
    known = np.asarray(range_known, bool)
    R_f = quat_to_matrix(result.quat)
    heights = np.where(known, np.asarray(range_m, float) * R_f[:, 2, 2], np.nan)
    use_z = np.ones(len(dt), bool) if z_source == "flow" else ~(known[:-1] & known[1:])
    fused = eskf_fuse(result.t, result.vel * dt[:, None], conf, heights, imu_t, accel_B, W_R_B_imu, result.pos[0],
                      config, use_z)
    seconds = {**result.seconds, "fusion": time.perf_counter() - t0}
    return dataclasses.replace(result, pos=fused.pos, vel=np.diff(fused.pos, axis=0) / dt[:, None],
                               seconds=seconds, fusion=fused)
