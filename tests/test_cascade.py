"""The coarse-to-fine cascade (prgflow.estimators.cascade): resampling, composition, gate and the name grammar."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from prgflow.data.pairs import synthesize_pair
from prgflow.errors import RegistryError
from prgflow.estimators import create_estimator, list_estimators
from prgflow.estimators.cascade import CascadeConfig, CascadeEstimator, cascade_card, undo_warp
from prgflow.estimators.protocol import EstimatorCard
from prgflow.estimators.registry import DEFAULT_NETWORK, kind_of
from prgflow.metrics import pair_errors


def _texture(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 255, (420, 420)).astype(np.float32), (0, 0), 3)
    img = 255 * (img - img.min()) / (img.max() - img.min())
    return np.repeat(img.astype(np.uint8)[..., None], 3, axis=2)


def _pair(h: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    p1, p2 = synthesize_pair(_texture(seed), np.asarray(h, float), (60, 60))
    return cv2.cvtColor(p1, cv2.COLOR_RGB2GRAY), cv2.cvtColor(p2, cv2.COLOR_RGB2GRAY)


@pytest.mark.parametrize("h", [(0.0, 0.1, -0.05), (0.2, -0.08, 0.12), (-0.15, 0.0, 0.0)])
def test_undo_warp_brings_p2_back_onto_p1(h):
    p1, p2 = _pair(h)
    back = undo_warp(p2[None], np.array([h]))[0]
    inner = np.s_[40:88, 40:88]  # inside what both patches saw
    err = np.abs(back[inner].astype(float) - p1[inner]).mean()
    assert err < 3.0 < np.abs(p2[inner].astype(float) - p1[inner]).mean()


def test_undo_warp_leaves_a_nan_label_s_patch_alone_and_keeps_channels():
    p = np.random.default_rng(1).integers(0, 255, (2, 128, 128, 3), dtype=np.uint8)
    out = undo_warp(p, np.array([[np.nan, 0, 0], [0.0, 0.05, 0.0]]))
    assert out.shape == p.shape and (out[0] == p[0]).all() and not (out[1] == p[1]).all()


class _Stub:
    """A network stand-in: answers ``answer(p1, p2)`` and counts the pairs it was asked about."""

    def __init__(self, name: str, answer) -> None:
        self.name, self.answer, self.pairs = name, answer, 0
        self.card = EstimatorCard(name, "network", f"stub {name}", parts=(name,), blank="finite")

    def estimate(self, p1, p2):
        self.pairs += len(p1)
        return np.array([self.answer(a, b) for a, b in zip(p1, p2)], float)


def _cascade(fine, *coarse, gate: float = 0.9) -> CascadeEstimator:
    cfg = CascadeConfig(gate_zncc=gate)
    return CascadeEstimator(fine, coarse, cascade_card("stub", fine.card, tuple(c.card for c in coarse), cfg), cfg)


def test_a_coarse_network_that_knows_the_motion_rescues_a_fine_one_that_does_not():
    truth = np.array([0.3, 0.25, -0.2])  # gamma2-sized: the fine stub answers "no motion"
    p1, p2 = _pair(truth)
    fine = _Stub("fine", lambda a, b: (0.0, 0.0, 0.0))
    near = truth + (0.02, -0.01, 0.01)  # a coarse answer, a few px off: the fine stub adds nothing
    coarse = _Stub("coarse", lambda a, b: near)
    h, source = _cascade(fine, coarse).estimate_with_sources(p1[None], p2[None])
    np.testing.assert_allclose(h[0], near, atol=1e-9)  # H(coarse) @ H(0) = the coarse answer
    assert source.tolist() == [1]


def test_the_composition_applies_the_fine_residual_after_the_coarse_warp():
    truth = np.array([0.2, 0.15, -0.1])
    p1, p2 = _pair(truth)
    hc = np.array([0.1, 0.1, 0.0])
    # the exact residual H(hc)^-1 H(truth): what a perfect fine network sees after undo_warp
    s = (1 + truth[0]) / (1 + hc[0]) - 1
    residual = np.array([s, (truth[1] - hc[1]) / (1 + hc[0]), (truth[2] - hc[2]) / (1 + hc[0])])
    fine = _Stub("fine", lambda a, b: residual)  # on the raw pair too: there it misaligns, so the cascade wins
    h = _cascade(fine, _Stub("coarse", lambda a, b: hc)).estimate(p1[None], p2[None])
    np.testing.assert_allclose(h[0], truth, atol=1e-9)


def test_a_fine_estimate_that_aligns_is_kept_and_the_coarse_networks_never_run():
    truth = np.array([0.0, 0.05, 0.02])
    p1, p2 = _pair(truth)
    fine, coarse = _Stub("fine", lambda a, b: truth), _Stub("coarse", lambda a, b: (0.3, 0.3, 0.3))
    h, source = _cascade(fine, coarse).estimate_with_sources(p1[None], p2[None])
    np.testing.assert_allclose(h[0], truth)
    assert source.tolist() == [0] and coarse.pairs == 0


def test_a_worse_cascade_never_replaces_the_fine_estimate():
    truth = np.array([0.0, 0.05, 0.02])
    p1, p2 = _pair(truth)
    fine, coarse = _Stub("fine", lambda a, b: truth), _Stub("coarse", lambda a, b: (0.3, 0.3, 0.3))
    h, source = _cascade(fine, coarse, gate=2.0).estimate_with_sources(p1[None], p2[None])  # always tried
    np.testing.assert_allclose(h[0], truth)
    assert source.tolist() == [0] and coarse.pairs == 1


def test_the_default_network_is_a_cascade_of_shipped_graphs():
    est = create_estimator(DEFAULT_NETWORK)
    assert est.card.kind == kind_of(DEFAULT_NETWORK) == "cascade"
    assert [m.card.kind for m in (est.fine, *est.coarse)] == ["runtime"] * 3
    assert DEFAULT_NETWORK in list_estimators(kind="cascade")
    assert create_estimator(DEFAULT_NETWORK + "+lk").card.kind == "refined"


@pytest.mark.parametrize("name, match", [
    ("resnet4-t2s2-large~", "two or more network names"),
    ("resnet4-t2s2-large~orb", "member 'orb' is a classical estimator"),
    ("resnet4-t2s2-large~no-such-net", "member 'no-such-net'"),
    ("resnet4-t2s2-large~vanilla4-t2s2-large-gamma2@no-such-runtime", "unknown runtime"),
])
def test_a_bad_cascade_name_is_one_clear_error(name, match):
    with pytest.raises(RegistryError, match=match) as err:
        create_estimator(name)
    assert "\n" not in str(err.value)


def test_a_member_that_is_no_network_is_refused_before_any_member_loads(monkeypatch):
    import prgflow.estimators.network as network

    def no_loading(*args, **kwargs):
        raise AssertionError("a member was loaded before the names were checked")

    monkeypatch.setattr(network, "pretrained_network", no_loading)
    with pytest.raises(RegistryError, match="member 'orb' is a classical estimator"):
        create_estimator("resnet4-t2s2-large~orb")


def test_on_large_motion_the_default_network_beats_its_fine_member():
    from prgflow.data.frozen import frozen_set

    fs = frozen_set("gamma2-clean", 40, "embedded:train")
    fine = create_estimator("resnet4-t2s2-large@ort-fp32")
    cascade = create_estimator(DEFAULT_NETWORK)
    e_fine = np.hypot(*pair_errors(fine.estimate(fs.p1, fs.p2), fs.labels))
    e_cascade = np.hypot(*pair_errors(cascade.estimate(fs.p1, fs.p2), fs.labels))
    assert np.median(e_cascade) < 0.6 * np.median(e_fine)
