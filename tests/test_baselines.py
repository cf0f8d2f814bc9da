"""Classical baselines: the robust fit, every registered baseline on known pairs, bad input, the bench."""

from __future__ import annotations

import json

import numpy as np
import pytest

from prgflow.baselines import BASELINES, get_baseline, list_baselines
from prgflow.baselines.fit import PATCH_CENTRE, RansacConfig, least_squares_fit, ransac_pseudo_similarity
from prgflow.data import synthesize_pair
from prgflow.data.procedural import procedural_image
from prgflow.errors import InputError, RegistryError
from prgflow.metrics import pair_errors

ESTIMATORS = [n for n in list_baselines() if n != "identity"]


def _matches(h: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    x1 = rng.uniform(0, 127, size=(n, 2))
    x2 = (1 + h[0]) * (x1 - PATCH_CENTRE) + PATCH_CENTRE + 150 * h[1:]
    return x1, x2


def test_ransac_recovers_known_transform_through_outliers() -> None:
    rng = np.random.default_rng(0)
    h = np.array([0.17, -0.12, 0.08])
    x1, x2 = _matches(h, 60, rng)
    x2[:25] = rng.uniform(0, 127, size=(25, 2))  # 40 % outliers
    np.testing.assert_allclose(ransac_pseudo_similarity(x1, x2), h, atol=1e-9)
    s, t = least_squares_fit(x1[25:], x2[25:])
    np.testing.assert_allclose([s, *(t / 150)], h, atol=1e-9)


def test_ransac_reports_failure_when_nothing_agrees() -> None:
    rng = np.random.default_rng(1)
    est = ransac_pseudo_similarity(rng.uniform(0, 127, (30, 2)), rng.uniform(0, 127, (30, 2)), RansacConfig(min_inliers=6))
    assert np.isnan(est).all()
    assert np.isnan(ransac_pseudo_similarity(np.zeros((2, 2)), np.zeros((2, 2)))).all()
    with pytest.raises(InputError, match="as many points"):
        ransac_pseudo_similarity(np.zeros((5, 2)), np.zeros((4, 2)))


@pytest.fixture(scope="module")
def known_pairs() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    image = procedural_image(2, 420)  # a corner-rich one (dead leaves)
    rng = np.random.default_rng(3)
    hs = rng.uniform(-1, 1, size=(6, 3)) * np.array([0.2, 0.15, 0.15])
    return [(*synthesize_pair(image, h, (30 + 10 * i, 40)), h) for i, h in enumerate(hs)]


@pytest.mark.parametrize("name", ESTIMATORS)
def test_every_baseline_recovers_known_pairs(name: str, known_pairs) -> None:
    b = get_baseline(name)
    pred = np.stack([b.estimate(p1, p2) for p1, p2, _ in known_pairs])
    truth = np.stack([h for *_, h in known_pairs])
    e_s, e_t = pair_errors(pred, truth)
    good = (e_s + e_t) < 1.5  # paper px
    assert good.sum() >= 5, (name, e_s, e_t)


@pytest.mark.parametrize("name", ESTIMATORS)
def test_no_estimate_on_blank_patches_is_nan_never_zero(name: str) -> None:
    blank = np.full((128, 128), 128, np.uint8)
    assert np.isnan(get_baseline(name).estimate(blank, blank)).all()


def test_identity_baseline_and_grey_rgb_agree(known_pairs) -> None:
    import cv2

    p1, p2, _ = known_pairs[0]
    assert np.array_equal(get_baseline("identity").estimate(p1, p2), np.zeros(3))
    g1, g2 = (cv2.cvtColor(p, cv2.COLOR_RGB2GRAY) for p in (p1, p2))
    for name in ("orb", "fft"):
        b = get_baseline(name)
        np.testing.assert_array_equal(b.estimate(p1, p2), b.estimate(g1[..., None], g2))
        np.testing.assert_allclose(b.estimate(p1, p2), b.estimate(p1 / 255.0, p2 / 255.0), atol=1e-12)


def test_bad_input_is_a_clear_error() -> None:
    b = get_baseline("orb")
    ok = np.zeros((128, 128), np.uint8)
    with pytest.raises(InputError, match="dtype int16"):
        b.estimate(ok.astype(np.int16), ok)
    with pytest.raises(InputError, match="shape"):
        b.estimate(np.zeros((2, 128, 128, 3), np.uint8), ok)
    with pytest.raises(InputError, match="too small"):
        b.estimate(np.zeros((8, 8), np.uint8), ok)
    with pytest.raises(InputError, match="NaN"):
        b.estimate(np.full((128, 128), np.nan), ok)
    with pytest.raises(InputError, match="same size"):
        b.estimate(ok, np.zeros((64, 64), np.uint8))
    with pytest.raises(RegistryError, match="known: "):
        get_baseline("surf2")


def test_registry_cards() -> None:
    assert list_baselines()[:7] == ["identity", "fft", "surf", "orb", "fast", "brisk", "harris"]
    assert set(list_baselines()) == set(BASELINES.names())
    for name in list_baselines():
        card = get_baseline(name).card
        assert card.name == name and card.algorithm
    assert "SIFT" in get_baseline("surf").card.substitute
    assert "contrib" in get_baseline("brisk").card.substitute


def test_bench_classical_cli_writes_rows(tmp_path, capsys) -> None:
    from prgflow.cli.main import main
    from prgflow.data import frozen_set
    from prgflow.metrics import summarize

    out = tmp_path / "rows.json"
    md = tmp_path / "table.md"
    rc = main(["bench", "classical", "--n", "6", "--methods", "identity,orb", "--json", str(out), "--markdown", str(md)])
    assert rc == 0
    rows = json.loads(out.read_text())
    assert len(rows) == 2 * 2 * 2  # methods x gammas x (clean, DA)
    need = {"method", "gamma", "da", "e_scale", "e_trans", "failure_rate", "ms_per_pair"}
    assert all(need <= set(r) for r in rows)
    ident = next(r for r in rows if r["method"] == "identity" and r["gamma"] == "gamma1" and not r["da"])
    fs = frozen_set("gamma1-clean", 6)
    assert ident["e_scale"] == pytest.approx(summarize(np.zeros((6, 3)), fs.labels).e_scale)
    text = md.read_text()
    assert "paper E_scale" in text and "| 11.4 | 10.3 |" in text  # paper column from the data file
    assert "### gamma2" in text


def test_bench_classical_rejects_unknown_method(capsys) -> None:
    from prgflow.cli.main import main

    assert main(["bench", "classical", "--n", "3", "--methods", "sift9"]) == 2
    assert "unknown classical baseline" in capsys.readouterr().err
