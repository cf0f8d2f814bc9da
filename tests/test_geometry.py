"""Warp conventions pinned down: round trips, group properties, direction, the two warp paths."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from prgflow.data.pairs import PairConfig, synthesize_pair
from prgflow.data.procedural import procedural_image
from prgflow.errors import InputError
from prgflow.geometry import (
    apply_homogeneous,
    get_warp,
    normalised_to_pixel,
    pixel_to_normalised,
    rescale_normalised,
    warp_image,
    warp_normalised_to_pixel,
    warp_pixel_to_normalised,
)

torch.set_num_threads(1)

small = st.floats(-0.4, 0.4, allow_nan=False)
PARAMS = {
    "translation": st.tuples(small, small),
    "scale": st.tuples(small),
    "pseudo_similarity": st.tuples(small, small, small),
    "similarity": st.tuples(small, small, small, st.floats(-1.0, 1.0)),
    "homography": st.tuples(*[st.floats(-0.2, 0.2)] * 6, *[st.floats(-0.05, 0.05)] * 2),
}


@pytest.mark.parametrize("family", sorted(PARAMS))
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_vector_matrix_round_trip(family: str, data: st.DataObject) -> None:
    fam = get_warp(family)
    v = np.array(data.draw(PARAMS[family]))
    np.testing.assert_allclose(fam.to_vector(fam.to_matrix(v)), v, atol=1e-12)


@pytest.mark.parametrize("family", sorted(PARAMS))
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_compose_with_inverse_is_identity(family: str, data: st.DataObject) -> None:
    fam = get_warp(family)
    v = np.array(data.draw(PARAMS[family]))
    np.testing.assert_allclose(fam.compose(v, fam.inverse(v)), np.zeros_like(v), atol=1e-10)
    np.testing.assert_allclose(fam.compose(fam.inverse(v), v), np.zeros_like(v), atol=1e-10)


@settings(max_examples=30, deadline=None)
@given(a=PARAMS["pseudo_similarity"], b=PARAMS["pseudo_similarity"], c=PARAMS["pseudo_similarity"])
def test_pseudo_similarity_is_a_group(a, b, c) -> None:
    fam = get_warp("pseudo_similarity")
    a, b, c = map(np.array, (a, b, c))
    # closed-form composition: (1+s_a)(1+s_b) zoom, t = (1+s_a) t_b + t_a
    ab = fam.compose(a, b)
    np.testing.assert_allclose(ab[0], (1 + a[0]) * (1 + b[0]) - 1, atol=1e-12)
    np.testing.assert_allclose(ab[1:], (1 + a[0]) * b[1:] + a[1:], atol=1e-12)
    np.testing.assert_allclose(fam.compose(fam.compose(a, b), c), fam.compose(a, fam.compose(b, c)), atol=1e-10)
    np.testing.assert_allclose(fam.compose(a, np.zeros(3)), a, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(u=st.floats(-1, 1), v=st.floats(-1, 1), w=st.integers(8, 400), h=st.integers(8, 400))
def test_pixel_normalised_round_trip(u: float, v: float, w: int, h: int) -> None:
    p = np.array([[u, v]])
    np.testing.assert_allclose(pixel_to_normalised(normalised_to_pixel(p, w, h), w, h), p, atol=1e-12)
    # edges at -1/+1: the centre of the top-left pixel is half a pixel inside
    np.testing.assert_allclose(normalised_to_pixel(np.array([[-1.0, -1.0]]), w, h), [[-0.5, -0.5]])


@settings(max_examples=20, deadline=None)
@given(v=PARAMS["pseudo_similarity"])
def test_warp_pixel_normalised_conjugation(v) -> None:
    m = get_warp("pseudo_similarity").to_matrix(np.array(v))
    mp = warp_normalised_to_pixel(m, 300, 300)
    np.testing.assert_allclose(warp_pixel_to_normalised(mp, 300, 300), m, atol=1e-12)
    # a point moves the same whether mapped in pixels or in normalised coordinates
    pt = np.array([[0.3, -0.2]])
    np.testing.assert_allclose(
        normalised_to_pixel(apply_homogeneous(m, pt), 300, 300),
        apply_homogeneous(mp, normalised_to_pixel(pt, 300, 300)),
        atol=1e-9,
    )


def test_rescale_normalised_divides_translation() -> None:
    m = get_warp("pseudo_similarity").to_matrix(np.array([0.1, 0.2, -0.1]))
    r = rescale_normalised(m, 128 / 300)
    np.testing.assert_allclose(r[:2, :2], m[:2, :2])
    np.testing.assert_allclose(r[:2, 2], m[:2, 2] * 300 / 128)


def _img(h: int = 64, w: int = 64, seed: int = 0) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    return torch.from_numpy(rng.uniform(0, 255, size=(1, 1, h, w))).float()


@pytest.mark.parametrize("k", [1, 3, 7])
def test_known_shift_moves_content_right_and_down(k: int) -> None:
    img = _img()
    w = img.shape[-1]
    for axis, vec in ((3, [k * 2 / w, 0.0]), (2, [0.0, k * 2 / w])):
        hmat = get_warp("translation").to_matrix(torch.tensor([vec], dtype=torch.float64)).float()
        out, valid = warp_image(img, hmat)
        src = img.narrow(axis, 0, w - k)
        dst = out.narrow(axis, k, w - k)
        torch.testing.assert_close(dst, src, atol=1e-3, rtol=0)
        assert valid.narrow(axis, 0, k).sum() == 0  # the uncovered strip is marked invalid


def test_positive_scale_zooms_in() -> None:
    img = torch.zeros(1, 1, 101, 101)
    img[0, 0, 50, 70] = 1.0  # 20 px right of the centre
    h = get_warp("scale").to_matrix(torch.tensor([[0.5]], dtype=torch.float64)).float()
    out, _ = warp_image(img, h)
    y, x = np.unravel_index(int(out[0, 0].argmax()), (101, 101))
    assert (y, x) == (50, 80)  # 20 * 1.5 = 30 px right of the centre


@pytest.mark.parametrize("h", [[0.0, 0.05, -0.03], [0.2, -0.15, 0.1], [-0.22, 0.18, 0.17]])
def test_torch_and_opencv_warp_paths_agree(h: list[float]) -> None:
    image = procedural_image(7, 400)
    cfg = PairConfig()
    p1, p2 = synthesize_pair(image, np.array(h), (30, 40), cfg)
    crop = torch.from_numpy(image[40:340, 30:330].astype(np.float32)).permute(2, 0, 1)[None]
    hmat = get_warp("pseudo_similarity").to_matrix(torch.tensor([h], dtype=torch.float64)).float()
    warped, valid = warp_image(crop, hmat)
    off = (300 - 128) // 2
    centre = warped[0, :, off : off + 128, off : off + 128].permute(1, 2, 0).numpy()
    inside = valid[0, 0, off : off + 128, off : off + 128].numpy() > 0
    inside[:2], inside[-2:], inside[:, :2], inside[:, -2:] = False, False, False, False
    diff = np.abs(centre - p2.astype(np.float32))[inside]
    assert inside.sum() > 1000
    assert diff.max() <= 1.0 + 1e-3, diff.max()
    np.testing.assert_array_equal(p1, image[40 + off : 40 + off + 128, 30 + off : 30 + off + 128])


def test_bad_shapes_are_clear_errors() -> None:
    with pytest.raises(InputError, match="3 parameters"):
        get_warp("pseudo_similarity").to_matrix(np.zeros(2))
    with pytest.raises(InputError, match=r"\[B, C, H, W\]"):
        warp_image(torch.zeros(3, 8, 8), torch.eye(3)[None])
    with pytest.raises(InputError, match="warps"):
        warp_image(torch.zeros(2, 1, 8, 8), torch.eye(3)[None])
