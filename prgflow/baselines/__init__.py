"""Classical baselines of the paper's Table "TradMethods", as a registry.

``get_baseline(name)`` builds a fresh estimator; ``list_baselines()`` lists the
names.  Every baseline has ``.estimate(p1, p2) -> np.ndarray[3]`` (``s, tx, ty``
in the crop-normalised label convention of :mod:`prgflow.data.pairs`; NaN =
no estimate) and a ``.card`` saying what OpenCV algorithm runs for it.
"""

from __future__ import annotations

from typing import Callable

from prgflow.baselines.base import Baseline, BaselineCard, as_grey_patch
from prgflow.baselines.descriptors import orb, orb_for_brisk, sift_for_surf
from prgflow.baselines.ecc import ECCBaseline
from prgflow.baselines.fourier_mellin import FourierMellinBaseline
from prgflow.baselines.identity import IdentityBaseline
from prgflow.baselines.tracking import fast_lk, harris_lk
from prgflow.registry import Registry

BASELINES: Registry[Callable[[], Baseline]] = Registry("classical baseline")
# order of the paper's table, then the extra
for _name, _factory in (
    ("identity", IdentityBaseline),
    ("fft", FourierMellinBaseline),
    ("surf", sift_for_surf),
    ("orb", orb),
    ("fast", fast_lk),
    ("brisk", orb_for_brisk),
    ("harris", harris_lk),
    ("ecc", ECCBaseline),
):
    BASELINES.add(_name, _factory)

TABLE_ORDER: tuple[str, ...] = ("identity", "fft", "surf", "orb", "fast", "brisk", "harris", "ecc")


def get_baseline(name: str) -> Baseline:
    """A new instance of classical baseline ``name`` (see :func:`list_baselines`).

    Networks, ``NAME+lk`` and ``px4flow`` behind the same one-pair interface:
    :func:`prgflow.estimators.one_pair_estimator`.
    """
    return BASELINES.get(name)()


def list_baselines(pattern: str = "*") -> list[str]:
    """Baseline names in the order of the paper's table (extras last)."""
    names = set(BASELINES.names(pattern))
    return [n for n in TABLE_ORDER if n in names] + sorted(names - set(TABLE_ORDER))


__all__ = ["BASELINES", "Baseline", "BaselineCard", "as_grey_patch", "get_baseline", "list_baselines"]
