"""The pair-estimator registry: every listed name on known pairs, blank input, batch = loop, grey = RGB;
every name form resolves to what the grammar says; unknown names fail with close matches.

Names that need a flight log (the oracle: tests/test_odometry_pipeline.py runs it on one) or an optional
package that is missing are skipped, as their card says.  Runtime names other than a few on the smallest
shipped network are slow (an ONNX export and, for int8, a calibration each): set PRGFLOW_SLOW_TESTS=1.
"""

from __future__ import annotations

import os
import shutil

import cv2
import numpy as np
import pytest

from prgflow.data import synthesize_pair
from prgflow.data.procedural import procedural_image
from prgflow.errors import ConfigError, InputError, RegistryError
from prgflow.estimators import KINDS, PairEstimator, create_estimator, list_estimators
from prgflow.estimators.registry import kind_of, prerequisites
from prgflow.metrics import pair_errors
from prgflow.optional import available

SMALL = "vanilla4-t2s2-small-half"  # the fastest shipped network
FAST_RUNTIMES = {f"{SMALL}@torch", f"{SMALL}@ort-fp32", f"{SMALL}@ort-int8"}
SLOW = pytest.mark.skipif(not os.environ.get("PRGFLOW_SLOW_TESTS"), reason="slow (an export each): PRGFLOW_SLOW_TESTS=1")
# median E_scale + E_trans (paper px) on the known pairs: classical and refined methods are sub-pixel on this
# texture; a network (also exported / int8) is within the paper's failure threshold (10 px)
TOLERANCE_PX = {"classical": 1.5, "refined": 1.5, "network": 10.0, "runtime": 10.0, "cascade": 10.0}


def _param(name: str):
    needs, requires = prerequisites(name)
    marks = []
    if needs:
        marks.append(pytest.mark.skip(reason=f"{name} needs {', '.join(needs)}"))
    missing = [m for m in requires if not available(m)]
    if missing:
        marks.append(pytest.mark.skip(reason=f"{name} needs the optional {', '.join(missing)}"))
    if kind_of(name) == "runtime" and name not in FAST_RUNTIMES:
        marks.append(SLOW)
    return pytest.param(name, marks=marks, id=name)


NAMES = [_param(n) for n in list_estimators()]


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    """``build(name)``: one estimator per name for the whole module (exports go to a temporary folder)."""
    from prgflow.deploy.runner import RuntimeConfig

    workdir = str(tmp_path_factory.mktemp("exports"))
    cache: dict[str, PairEstimator] = {}

    def get(name: str) -> PairEstimator:
        if name not in cache:
            cache[name] = create_estimator(name, device="cpu", runtime_config=RuntimeConfig(workdir=workdir))
        return cache[name]

    return get


@pytest.fixture(scope="module")
def pairs():
    """Known pairs on a corner-rich texture: ``(p1, p2)`` RGB uint8 ``[4, 128, 128, 3]`` and the labels ``[4, 3]``,
    with zoom, and the same shifts without zoom (for translation-only methods)."""
    image = procedural_image(2, 420)
    shifts = np.array([[0.04, -0.03], [-0.05, 0.02], [0.03, 0.05], [-0.02, -0.04]])
    out = {}
    for zoom in (True, False):
        hs = np.column_stack([np.array([0.05, -0.06, 0.08, -0.04]) if zoom else np.zeros(4), shifts])
        cut = [synthesize_pair(image, h, (30 + 15 * i, 40 + 10 * i)) for i, h in enumerate(hs)]
        out[zoom] = (np.stack([a for a, _ in cut]), np.stack([b for _, b in cut]), hs)
    return out


@pytest.mark.parametrize("name", NAMES)
def test_every_estimator_recovers_known_pairs(name: str, build, pairs) -> None:
    est = build(name)
    assert isinstance(est, PairEstimator) and est.name == name
    assert est.card.name == name and est.card.kind == kind_of(name) and est.card.kind in KINDS
    assert (est.card.needs, est.card.requires) == prerequisites(name)
    p1, p2, truth = pairs[est.card.estimates_zoom]
    h = est.estimate(p1, p2)
    assert h.shape == (len(p1), 3) and h.dtype == np.float64
    if name == "identity":  # answers 0 (refined, identity+lk recovers the pairs)
        assert np.array_equal(h, np.zeros_like(h))
        return
    if not est.card.estimates_zoom:
        assert np.all(h[:, 0] == 0)
    e_s, e_t = pair_errors(h, truth)
    assert np.median(e_s + e_t) < TOLERANCE_PX[est.card.kind], (name, e_s, e_t)


@pytest.mark.parametrize("name", NAMES)
def test_blank_patches_give_what_the_card_says(name: str, build) -> None:
    """Classical methods: NaN rows, never an exception or zeros.  Networks (also exported or refined from a
    network's start): a finite answer, always; their score (estimate_with_score) says not to trust it."""
    est = build(name)
    blank = np.full((2, 128, 128), 128, np.uint8)
    h = est.estimate(blank, blank)
    assert h.shape == (2, 3)
    if est.card.blank == "nan":
        assert np.isnan(h).all(), h
    else:
        assert np.isfinite(h).all(), h
    if hasattr(est, "estimate_with_score") and est.card.kind != "classical":
        _, score = est.estimate_with_score(blank, blank)
        assert score.shape == (2,) and not (score > 0.5).any(), score  # nothing certifies a blank pair


@pytest.mark.parametrize("name", NAMES)
def test_a_batch_equals_its_pairs_one_by_one(name: str, build, pairs) -> None:
    est = build(name)
    p1, p2, _ = pairs[True]
    batch = est.estimate(p1, p2)
    loop = np.concatenate([est.estimate(p1[k], p2[k]) for k in range(len(p1))])
    np.testing.assert_allclose(batch, loop, rtol=0, atol=1e-5, equal_nan=True)
    if est.card.kind == "classical":
        np.testing.assert_array_equal(batch, loop)


@pytest.mark.parametrize("name", NAMES)
def test_grey_input_equals_the_same_image_as_rgb(name: str, build, pairs) -> None:
    est = build(name)
    if not est.card.grey:
        pytest.skip(f"{name} takes RGB")
    p1, p2, _ = pairs[True]
    g1 = np.stack([cv2.cvtColor(p, cv2.COLOR_RGB2GRAY) for p in p1])
    g2 = np.stack([cv2.cvtColor(p, cv2.COLOR_RGB2GRAY) for p in p2])
    grey = est.estimate(g1[..., None], g2[..., None])
    rgb = est.estimate(np.repeat(g1[..., None], 3, -1), np.repeat(g2[..., None], 3, -1))
    np.testing.assert_allclose(grey, rgb, rtol=0, atol=1e-5, equal_nan=True)
    np.testing.assert_allclose(grey, est.estimate(g1, g2), rtol=0, atol=0, equal_nan=True)  # [N, 128, 128] is grey too


# --- the name forms ---------------------------------------------------------------------------------------


def test_the_listing_is_unique_and_filters_by_pattern_and_kind() -> None:
    names = list_estimators()
    assert len(names) == len(set(names))
    assert {"fft", "orb", "px4flow", "oracle", "resnet4-t2s2-large", "resnet4-t2s2-large+lk",
            "resnet4-t2s2-large@ort-int8"} <= set(names)
    assert list_estimators("fft*") == ["fft", "fft+lk"]
    assert set(list_estimators(kind="classical")) == {"identity", "fft", "surf", "orb", "fast", "brisk", "harris",
                                                      "ecc", "px4flow"}
    assert list_estimators(kind="oracle") == ["oracle"]
    assert all("@" in n for n in list_estimators(kind="runtime"))
    assert not any(":" in n for n in names)  # weights and architectures never share a name
    with pytest.raises(RegistryError, match="kinds: classical"):
        list_estimators(kind="deep")


def test_a_plain_name_is_shipped_weights_and_arch_is_an_untrained_architecture() -> None:
    shipped = create_estimator(SMALL, device="cpu")
    untrained = create_estimator("arch:" + SMALL)
    assert shipped.card.trained and not untrained.card.trained
    assert shipped.card.resolution == untrained.card.resolution == 64
    p = np.random.default_rng(0).integers(0, 255, (1, 128, 128), np.uint8)
    assert not np.allclose(shipped.estimate(p, p), untrained.estimate(p, p))
    legacy = create_estimator("vanilla:small:Tx2,Sx2:half")  # the old colon spelling: an architecture
    assert not legacy.card.trained and legacy.card.parts == (SMALL,)
    np.testing.assert_array_equal(create_estimator("arch:vanilla:small:Tx2,Sx2:half").estimate(p, p), legacy.estimate(p, p))
    with pytest.raises(ConfigError, match="half"):
        create_estimator("arch:vanilla:small:Tx2,Sx2:quarter")
    with pytest.raises(RegistryError, match="arch:squeezenet4-t2s2-large"):  # an architecture no weights exist for
        create_estimator("squeezenet4-t2s2-large")
    with pytest.raises(RegistryError, match="unknown architecture 'resnet9'"):
        create_estimator("arch:resnet9")


def test_run_folders_and_safetensors_files_load_as_the_shipped_weights(tmp_path) -> None:
    from prgflow.estimator import PRETRAINED_DIR

    run = tmp_path / "run"
    shutil.copytree(os.path.join(PRETRAINED_DIR, SMALL), run)
    p = np.random.default_rng(1).integers(0, 255, (2, 128, 128), np.uint8)
    ref = create_estimator(SMALL, device="cpu").estimate(p, p)
    for name in (str(run), str(run / "model.safetensors")):
        est = create_estimator(name, device="cpu")
        assert est.card.kind == "network" and est.card.trained
        np.testing.assert_array_equal(est.estimate(p, p), ref)
    from prgflow.errors import CheckpointError

    with pytest.raises(CheckpointError, match="not found"):
        create_estimator(str(tmp_path / "missing.safetensors"))


def test_refined_and_runtime_names_compose() -> None:
    est = create_estimator("fft+lk")
    assert est.card.kind == "refined" and est.card.parts == ("fft", "lucas-kanade")
    assert create_estimator(f"{SMALL}@torch+lk").card.parts == (SMALL, "torch", "lucas-kanade")
    with pytest.raises(RegistryError, match="cannot refine 'nonsense'"):
        create_estimator("nonsense+lk")
    with pytest.raises(RegistryError, match="cannot refine 'fft\\+lk'"):
        create_estimator("fft+lk+lk")
    with pytest.raises(RegistryError, match="unknown runtime 'ort'.*ort-fp32"):
        create_estimator(f"{SMALL}@ort")
    with pytest.raises(RegistryError, match="'fft' is not a network"):
        create_estimator("fft@torch")  # a classical baseline has no graph to export


def test_the_oracle_needs_its_flight_log() -> None:
    from prgflow.estimators.oracle import ORACLE_CARD

    assert ORACLE_CARD.needs == ("log",) and ORACLE_CARD.kind == "oracle"
    with pytest.raises(InputError, match="flight log"):
        create_estimator("oracle")


def test_an_unknown_name_lists_close_matches() -> None:
    with pytest.raises(RegistryError, match=r"unknown estimator 'resnet4-t2s2-larg' \(did you mean resnet4-t2s2-large"):
        create_estimator("resnet4-t2s2-larg")
    with pytest.raises(RegistryError, match="did you mean fft"):
        create_estimator("fftt")
    for bad in ("", "  ", None, 3):
        with pytest.raises(RegistryError, match="non-empty string"):
            create_estimator(bad)


def test_the_old_resolvers_go_through_the_registry() -> None:
    from prgflow.estimators.deploy_model import load_model
    from prgflow.estimators import one_pair_estimator as get_baseline
    from prgflow.odometry.flow_estimators import build_flow_estimator

    p = np.random.default_rng(2).integers(0, 255, (128, 128), np.uint8)
    net = create_estimator(SMALL, device="cpu")
    np.testing.assert_array_equal(get_baseline(SMALL).estimate(p, p), net.estimate(p, p)[0])
    assert get_baseline("px4flow").card.name == "px4flow"
    flow = build_flow_estimator("px4flow")
    assert flow.name == "px4flow" and not flow.estimates_zoom and not flow.batched
    assert build_flow_estimator(SMALL).batched
    assert not load_model("vanilla2-ps2-small-half").pretrained  # the deploy commands' old plain spelling
    assert load_model("vanilla1-ps1-small-half").pretrained  # a shipped name is the shipped network
    with pytest.raises(Exception, match="classical estimator, not a network"):
        load_model("fft")
