"""Damaged flight logs: what to do per sensor (:class:`LogPolicy`), and doing it (:func:`apply_policy`).

A user picks one policy per sensor (API ``LogPolicy(imu=..., range=..., frame=...)``,
command line ``--on-bad-imu``, ``--on-bad-range``, ``--on-bad-frame``):

``imu`` (gyro, accelerometer and magnetometer): ``refuse`` | ``skip``
    What is bad: NaN/inf samples, garbage or cut lines, stamps out of order or
    duplicated, gaps longer than ``imu_max_gap_s``, and camera frames the IMU
    (or the magnetometer) does not cover.  ``refuse`` (default) stops with one
    line naming the file and the problem.  ``skip`` drops the bad samples,
    bridges the gaps (the attitude filter integrates across them) and drops the
    camera frames outside the IMU's time span.
``range`` (sonar / altimeter): ``refuse`` | ``hold`` | ``skip``
    What is bad: garbage lines and stamps out of order (dropped under ``hold``
    and ``skip``), and used frames farther than the altimeter's ``max_hold_s``
    from a valid reading (a NaN run, a range log shorter than the flight).
    Short dropouts are normal sonar behaviour and are interpolated under every
    policy.  ``refuse`` (default) stops; ``hold`` keeps the last valid height
    for those frames; ``skip`` leaves them without a height measurement: the
    estimated zoom carries the depth and the flow the vertical position.
``frame`` (camera frames): ``refuse`` | ``skip``
    What is bad: a frame that is missing, unreadable, truncated or of another
    size, a garbage line in the frame list, a stamp out of order.  ``refuse``
    (default) stops; ``skip`` leaves those frames out (pairs form over the
    remaining frames; a frame that fails to decode during the run leaves its
    two pairs without an estimate, so the velocity is held).

Whatever was affected is counted in ``FlightLog.issues`` and
``OdometryResult.issues`` as ``{sensor: {what: count}}`` with ``what`` one of
``samples_dropped``, ``gaps_bridged``, ``frames_dropped`` (imu, mag),
``samples_dropped``, ``frames_held``, ``frames_unmeasured`` (range) and
``frames_skipped`` (frame).  Pure NumPy.

Convention: times in seconds on the log's one clock (:mod:`prgflow.flightlog`).
"""

from __future__ import annotations

import bisect
import dataclasses
import logging
from dataclasses import dataclass
from typing import Callable

import numpy as np

from prgflow.errors import ConfigError, InputError
from prgflow.flightlog import FlightLog

log_ = logging.getLogger(__name__)

# sensor -> the policies that make sense for it (the first is the default)
POLICIES: dict[str, tuple[str, ...]] = {
    "imu": ("refuse", "skip"),
    "range": ("refuse", "hold", "skip"),
    "frame": ("refuse", "skip"),
}


@dataclass(frozen=True)
class LogPolicy:
    """One policy per sensor (module docstring); the defaults refuse every damaged log."""

    imu: str = "refuse"
    range: str = "refuse"
    frame: str = "refuse"
    imu_max_gap_s: float = 0.1  # longer IMU gaps inside the camera's span are refused or bridged

    def __post_init__(self) -> None:
        for sensor, allowed in POLICIES.items():
            value = getattr(self, sensor)
            if value not in allowed:
                raise ConfigError(f"--on-bad-{sensor} / LogPolicy({sensor}=...) must be one of {', '.join(allowed)}, got {value!r}")
        if not self.imu_max_gap_s > 0:
            raise ConfigError(f"imu_max_gap_s must be positive, got {self.imu_max_gap_s}")


def hint(sensor: str, value: str) -> str:
    """How to choose ``value`` for ``sensor``, on the command line and in the API."""
    return f"--on-bad-{sensor} {value} (LogPolicy({sensor}={value!r}))"


def count_issue(issues: dict, sensor: str, what: str, n: int) -> None:
    """Add ``n`` to ``issues[sensor][what]`` (nothing when ``n`` is 0)."""
    if n:
        counts = issues.setdefault(sensor, {})
        counts[what] = counts.get(what, 0) + int(n)


def source_of(log: FlightLog, sensor: str) -> str:
    """Where ``sensor``'s data came from (a file, a bag topic), for messages."""
    return str(log.meta.get("sources", {}).get(sensor) or f"{log.name} ({sensor})")


def increasing_subset(t: np.ndarray) -> np.ndarray:
    """Mask of the longest strictly increasing run-through of finite ``t`` (drops stamps out of order).

    One stray stamp (a cut line read as a tiny number, a jump into the future)
    costs one sample, not everything after it, which a running maximum would.
    """
    t = np.asarray(t, dtype=np.float64)
    finite = np.isfinite(t)
    if finite.all() and (t.size < 2 or np.all(np.diff(t) > 0)):
        return np.ones(t.size, bool)
    tails: list[float] = []  # smallest tail of an increasing subsequence of each length
    tail_idx: list[int] = []
    prev = np.full(t.size, -1)
    for i in np.flatnonzero(finite):
        k = bisect.bisect_left(tails, t[i])
        if k < len(tails) and tails[k] == t[i]:
            continue  # a duplicate: the first of equal stamps is kept
        if k == len(tails):
            tails.append(t[i])
            tail_idx.append(i)
        else:
            tails[k], tail_idx[k] = t[i], i
        prev[i] = tail_idx[k - 1] if k else -1
    keep = np.zeros(t.size, bool)
    i = tail_idx[-1] if tail_idx else -1
    while i >= 0:
        keep[i] = True
        i = prev[i]
    return keep


def stamp_problem(t: np.ndarray) -> str | None:
    """What is wrong with stamps ``t`` (not finite, duplicated, unsorted), or None."""
    t = np.asarray(t, dtype=np.float64)
    if t.size and not np.all(np.isfinite(t)):
        return f"{int((~np.isfinite(t)).sum())} timestamps are NaN/inf"
    if t.size > 1 and np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        kind = "duplicated" if t[i + 1] == t[i] else "unsorted"
        return f"timestamps are {kind} at sample {i} ({t[i]:.9f} then {t[i + 1]:.9f} s)"
    return None


class SubsetFrames:
    """``load_frame`` of a log restricted to some of its frames: ``i -> inner(index[i])``."""

    def __init__(self, inner: Callable[[int], np.ndarray], index: np.ndarray) -> None:
        self.inner = inner
        self.index = np.asarray(index, dtype=np.int64)

    def __call__(self, i: int) -> np.ndarray:
        return self.inner(int(self.index[int(i)]))


def keep_frames(log: FlightLog, keep: np.ndarray) -> FlightLog:
    """``log`` with only the frames where ``keep`` is True (timestamps and loader together)."""
    index = np.flatnonzero(keep)
    if len(index) == len(log):
        return log
    return dataclasses.replace(log, cam_t=np.asarray(log.cam_t)[index], load_frame=SubsetFrames(log.load_frame, index))


def _imu_bad_rows(log: FlightLog, policy: LogPolicy, issues: dict) -> np.ndarray:
    """Mask of IMU rows to keep: NaN/inf rows and stamps out of order refused or dropped."""
    t = np.asarray(log.imu_t, dtype=np.float64)
    keep = np.ones(t.size, bool)
    for sensor, name, values in (("imu", "gyro", log.gyro), ("imu", "accel", log.accel), ("mag", "mag", log.mag)):
        if values is None:
            continue
        bad = ~np.isfinite(np.asarray(values, dtype=np.float64)).all(axis=1) & keep
        if not bad.any():
            continue
        if policy.imu == "refuse":
            raise InputError(
                f"{source_of(log, sensor)}: {name} has {int(bad.sum())} NaN/inf samples (first at t={t[bad][0]:.6f} s); "
                f"drop or interpolate them, or pass {hint('imu', 'skip')}"
            )
        count_issue(issues, sensor, "samples_dropped", int(bad.sum()))
        keep &= ~bad
    problem = stamp_problem(t[keep])
    if problem is not None:
        if policy.imu == "refuse":
            raise InputError(f"{source_of(log, 'imu')}: {problem}; sort the log and drop duplicates, or pass {hint('imu', 'skip')}")
        ordered = increasing_subset(np.where(keep, t, np.nan))
        count_issue(issues, "imu", "samples_dropped", int((keep & ~ordered).sum()))
        keep &= ordered
    return keep


def _drop_imu_rows(log: FlightLog, keep: np.ndarray) -> FlightLog:
    if keep.all():
        return log
    pick = lambda a: None if a is None else np.asarray(a)[keep]  # noqa: E731
    return dataclasses.replace(log, imu_t=pick(log.imu_t), gyro=pick(log.gyro), accel=pick(log.accel), mag=pick(log.mag))


def imu_gaps(imu_t: np.ndarray, t0: float, t1: float, max_gap_s: float) -> list[tuple[float, float]]:
    """``(start, end)`` of every IMU gap longer than ``max_gap_s`` that overlaps ``[t0, t1]``."""
    t = np.asarray(imu_t, dtype=np.float64)
    if t.size < 2:
        return []
    dt = np.diff(t)
    k = np.flatnonzero((dt > max_gap_s) & (t[1:] > t0) & (t[:-1] < t1))
    return [(float(t[i]), float(t[i + 1])) for i in k]


def _check_imu_time(log: FlightLog, policy: LogPolicy, issues: dict) -> FlightLog:
    """Gaps inside, and coverage of, the camera's time span."""
    cam_t = np.asarray(log.cam_t, dtype=np.float64)
    imu_t = np.asarray(log.imu_t, dtype=np.float64)
    src = source_of(log, "imu")
    if imu_t.size < 2:
        raise InputError(f"{src}: {imu_t.size} usable IMU samples; the attitude filter needs the IMU over the whole flight")
    tol = policy.imu_max_gap_s
    covered = (cam_t >= imu_t[0] - tol) & (cam_t <= imu_t[-1] + tol)
    if not covered.all():
        if policy.imu == "refuse":
            raise InputError(
                f"{src}: the IMU covers {imu_t[0]:.3f}-{imu_t[-1]:.3f} s but the camera {cam_t[0]:.3f}-{cam_t[-1]:.3f} s "
                f"({int((~covered).sum())} of {cam_t.size} frames without IMU; is the file cut short?); "
                f"give the whole log, or pass {hint('imu', 'skip')} to drop those frames"
            )
        count_issue(issues, "imu", "frames_dropped", int((~covered).sum()))
        log = keep_frames(log, covered)
        cam_t = cam_t[covered]
        if cam_t.size < 2:
            raise InputError(f"{src}: the IMU covers fewer than two camera frames; nothing left to run on")
    gaps = imu_gaps(imu_t, cam_t[0], cam_t[-1], policy.imu_max_gap_s)
    if gaps:
        if policy.imu == "refuse":
            a, b = max(gaps, key=lambda g: g[1] - g[0])
            raise InputError(
                f"{src}: {len(gaps)} gap(s) longer than {policy.imu_max_gap_s:g} s in the IMU during the flight, the longest "
                f"{b - a:.3f} s from t={a:.3f} s; give the whole log, or pass {hint('imu', 'skip')} to bridge them"
            )
        count_issue(issues, "imu", "gaps_bridged", len(gaps))
    return log


def _check_frames(log: FlightLog, policy: LogPolicy, issues: dict) -> FlightLog:
    problem = stamp_problem(log.cam_t)
    if problem is None:
        return log
    if policy.frame == "refuse":
        raise InputError(f"{source_of(log, 'cam')}: camera {problem}; sort the frame list, or pass {hint('frame', 'skip')}")
    keep = increasing_subset(log.cam_t)
    count_issue(issues, "frame", "frames_skipped", int((~keep).sum()))
    return keep_frames(log, keep)


def _check_range_stamps(log: FlightLog, policy: LogPolicy, issues: dict) -> FlightLog:
    t = np.asarray(log.range_t, dtype=np.float64)
    problem = stamp_problem(t)
    if problem is None:
        return log
    if policy.range == "refuse":
        raise InputError(f"{source_of(log, 'range')}: {problem}; sort the log, or pass {hint('range', 'skip')} to drop them")
    keep = increasing_subset(t)
    count_issue(issues, "range", "samples_dropped", int((~keep).sum()))
    return dataclasses.replace(log, range_t=t[keep], range_m=np.asarray(log.range_m)[keep])


def apply_policy(log: FlightLog, policy: LogPolicy = LogPolicy()) -> FlightLog:
    """Check ``log``'s stamps, NaN samples, IMU gaps and coverage; refuse or repair per ``policy``.

    Returns ``log`` itself when nothing is wrong, else a repaired copy whose
    ``issues`` count what was dropped, bridged or skipped (the range's
    frame-time policy is applied by the pipeline, which knows the frames it
    uses and the altimeter's gating).  Running it twice changes nothing more.
    """
    m = len(log.imu_t)
    for name, a in (("gyro", log.gyro), ("accel", log.accel)):
        if np.shape(a) != (m, 3):
            raise InputError(f"{log.name}: {name} must be [{m}, 3], got {np.shape(a)}")
    if log.mag is not None and np.shape(log.mag) != (m, 3):
        raise InputError(f"{log.name}: mag must be [{m}, 3] (one sample per IMU stamp), got {np.shape(log.mag)}")
    if len(log.range_m) != len(log.range_t):
        raise InputError(f"{log.name}: {len(log.range_t)} range stamps but {len(log.range_m)} range readings")
    issues: dict = {}
    out = _check_frames(log, policy, issues)
    if len(out) < 2:
        raise InputError(f"{source_of(log, 'cam')}: needs at least two camera frames, has {len(out)}")
    out = _drop_imu_rows(out, _imu_bad_rows(out, policy, issues))
    out = _check_imu_time(out, policy, issues)
    out = _check_range_stamps(out, policy, issues)
    merged = merge_issues(log.issues, issues)
    if "gaps_bridged" in issues.get("imu", {}):  # the gaps stay in the log: a second pass finds them again
        merged["imu"]["gaps_bridged"] = issues["imu"]["gaps_bridged"]
    if out is log and merged == log.issues:
        return log
    for sensor, counts in issues.items():
        log_.warning("%s: %s %s", log.name, sensor, ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in counts.items()))
    return dataclasses.replace(out, issues=merged)


def merge_issues(*parts: dict) -> dict:
    """Sum of several ``{sensor: {what: count}}``."""
    total: dict = {}
    for part in parts:
        for sensor, counts in (part or {}).items():
            for what, n in counts.items():
                count_issue(total, sensor, what, n)
    return total


def mag_at_imu(
    imu_t: np.ndarray, mag_t: np.ndarray, mag: np.ndarray, cam_t: np.ndarray, policy: LogPolicy, source: str, issues: dict
) -> np.ndarray | None:
    """Magnetometer samples ``[K, 3]`` at ``mag_t`` -> ``[M, 3]`` at the IMU stamps (linear interpolation).

    Bad magnetometer samples (NaN, stamps out of order) are refused or dropped
    under the IMU policy.  Where, inside the camera's span, the magnetometer
    does not reach (its log ends early, or a gap longer than ``imu_max_gap_s``)
    the IMU policy refuses, or the samples become NaN so that
    :func:`apply_policy` drops those IMU rows (and the frames they leave
    uncovered).  None when ``skip`` leaves fewer than two samples (the
    attitude filter then runs without magnetometer).
    """
    imu_t, mag_t = np.asarray(imu_t, np.float64), np.asarray(mag_t, np.float64)
    mag = np.asarray(mag, np.float64).reshape(len(mag_t), -1)[:, :3]
    keep = np.isfinite(mag).all(axis=1)
    if not keep.all() and policy.imu == "refuse":
        first = mag_t[~keep][0]
        raise InputError(f"{source}: {int((~keep).sum())} NaN/inf magnetometer samples (first at t={first:.6f} s); "
                         f"drop them, or pass {hint('imu', 'skip')}")
    problem = stamp_problem(mag_t[keep])
    if problem is not None and policy.imu == "refuse":
        raise InputError(f"{source}: {problem}; sort the log and drop duplicates, or pass {hint('imu', 'skip')}")
    keep &= increasing_subset(np.where(keep, mag_t, np.nan))
    count_issue(issues, "mag", "samples_dropped", int((~keep).sum()))
    mag_t, mag = mag_t[keep], mag[keep]
    if len(mag_t) < 2:
        if policy.imu == "refuse":
            raise InputError(f"{source}: {len(mag_t)} usable magnetometer samples; remove the file to run without it")
        return None
    if len(mag_t) == len(imu_t) and np.array_equal(mag_t, imu_t):
        out = mag.copy()
    else:
        out = np.stack([np.interp(imu_t, mag_t, mag[:, k]) for k in range(3)], axis=1)
    tol = policy.imu_max_gap_s
    in_flight = (imu_t >= cam_t[0] - tol) & (imu_t <= cam_t[-1] + tol) if len(cam_t) else np.zeros(len(imu_t), bool)
    j = np.clip(np.searchsorted(mag_t, imu_t), 1, len(mag_t) - 1)
    in_gap = (mag_t[j] - mag_t[j - 1] > tol) & (imu_t > mag_t[j - 1]) & (imu_t < mag_t[j])
    uncovered = in_flight & ((imu_t < mag_t[0] - tol) | (imu_t > mag_t[-1] + tol) | in_gap)
    if uncovered.any():
        if policy.imu == "refuse":
            raise InputError(
                f"{source}: the magnetometer covers {mag_t[0]:.3f}-{mag_t[-1]:.3f} s"
                f"{' with gaps' if in_gap.any() else ''} but the camera {cam_t[0]:.3f}-{cam_t[-1]:.3f} s "
                f"({int(uncovered.sum())} IMU samples without it; is the file cut short?); "
                f"give the whole log, or pass {hint('imu', 'skip')}"
            )
        out[uncovered] = np.nan
    return out
