"""Range-finder (sonar) gating: dropouts, out-of-range readings and spikes. Pure NumPy.

Convention: ``range_m`` is the distance along body -z to the floor in metres
(:mod:`prgflow.flightlog`); NaN marks a dropout.  A reading is *valid* when it
is finite, inside ``[min_m, max_m]`` (a sonar's blind zone and reach) and
within ``spike_m`` of the running median of its ``window`` neighbours (spikes
from the frame, propellers or a second echo).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter

from prgflow.errors import InputError


@dataclass(frozen=True)
class AltimeterConfig:
    min_m: float = 0.2
    max_m: float = 5.0
    window: int = 7  # samples of the running median
    spike_m: float = 0.15  # max distance from the running median
    max_hold_s: float = 0.5  # beyond this from a valid sample the altitude is unknown


def gate_ranges(t: np.ndarray, range_m: np.ndarray, cfg: AltimeterConfig = AltimeterConfig()) -> np.ndarray:
    """Boolean ``[R]`` mask of valid readings."""
    t = np.asarray(t, float)
    r = np.asarray(range_m, float)
    if t.shape != r.shape or t.ndim != 1:
        raise InputError(f"range times {t.shape} and readings {r.shape} must be matching 1-D arrays")
    ok = np.isfinite(r) & (r >= cfg.min_m) & (r <= cfg.max_m)
    if ok.sum() >= 3:
        # median of the in-range readings only, so dropouts do not drag it down
        med = np.full_like(r, np.nan)
        med[ok] = median_filter(r[ok], size=cfg.window, mode="nearest")
        ok &= np.abs(r - med) <= cfg.spike_m
    return ok


def altitude_at(
    t_query: np.ndarray, t: np.ndarray, range_m: np.ndarray, cfg: AltimeterConfig = AltimeterConfig()
) -> tuple[np.ndarray, np.ndarray]:
    """Gated ranges linearly interpolated at ``t_query``: ``(range [Q], known [Q])``.

    ``known`` is False (and the range NaN) where no valid reading lies within
    ``max_hold_s``; the caller then propagates altitude itself (the pipeline
    uses the estimated zoom, ``Z1 = Z0 / (1 + s)``).
    """
    t_query = np.asarray(t_query, float)
    ok = gate_ranges(t, range_m, cfg)
    tv, rv = np.asarray(t, float)[ok], np.asarray(range_m, float)[ok]
    if tv.size == 0:
        return np.full(t_query.shape, np.nan), np.zeros(t_query.shape, bool)
    out = np.interp(t_query, tv, rv)
    j = np.clip(np.searchsorted(tv, t_query), 0, tv.size - 1)
    nearest = np.minimum(np.abs(tv[j] - t_query), np.abs(tv[np.maximum(j - 1, 0)] - t_query))
    known = nearest <= cfg.max_hold_s
    out[~known] = np.nan
    return out, known
