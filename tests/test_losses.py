"""Losses against known values and second implementations (skimage SSIM, OpenCV Harris)."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest
import torch
from skimage.metrics import structural_similarity

from prgflow.data.pairs import PairConfig, sample_pair
from prgflow.data.procedural import procedural_image
from prgflow.losses import (
    DISTANCES,
    TRANSFORMS,
    AdaptiveRobust,
    LossSpecError,
    SelfSupervisedLoss,
    charbonnier_distance,
    distillation_loss,
    grey,
    harris_response,
    high_pass,
    l1_distance,
    parse_loss,
    projection_loss,
    rho_exact,
    rho_safe,
    shi_tomasi_response,
    ssim_distance,
    ssim_map,
    supervised_loss,
    warp_patch,
)
from prgflow.losses.photometric import gaussian_kernel1d, separable_filter
from prgflow.losses.robust import alpha_from_latent, latent_from_alpha
from prgflow.losses.shorthand import parse_transform_expr as parse_transform

torch.set_num_threads(1)
X = torch.linspace(-3, 3, 61, dtype=torch.float64)


# --- Barron's robust loss -----------------------------------------------------


@pytest.mark.parametrize(
    "alpha, reference",
    [
        (2.0, lambda x: 0.5 * x**2),  # L2
        (1.0, lambda x: torch.sqrt(x**2 + 1) - 1),  # Charbonnier / pseudo-Huber
        (0.0, lambda x: torch.log1p(0.5 * x**2)),  # Cauchy
        (-1e6, lambda x: 1 - torch.exp(-0.5 * x**2)),  # Welsch as alpha -> -inf
    ],
)
def test_robust_reduces_to_named_losses(alpha, reference):
    np.testing.assert_allclose(rho_safe(X, alpha).numpy(), reference(X).numpy(), rtol=2e-4, atol=1e-4)  # eps = 1e-5


@pytest.mark.parametrize("alpha", [-2.0, 0.5, 1.5, 3.0])
def test_robust_safe_form_matches_exact_general_form(alpha):
    np.testing.assert_allclose(rho_safe(X, alpha, 0.7).numpy(), rho_exact(X, alpha, 0.7).numpy(), rtol=1e-4, atol=1e-6)


def test_robust_exact_limits_are_the_named_losses():
    np.testing.assert_allclose(rho_exact(X, 0.0).numpy(), torch.log1p(0.5 * X**2).numpy())
    np.testing.assert_allclose(rho_exact(X, 1.0).numpy(), (torch.sqrt(X**2 + 1) - 1).numpy(), atol=1e-12)


def test_learnable_alpha_stays_in_range_and_rho_grows_with_alpha():
    assert alpha_from_latent(torch.tensor([-50.0, 0.0, 50.0])).min() > 0
    assert alpha_from_latent(torch.tensor([50.0])).item() < 2
    assert alpha_from_latent(torch.tensor(latent_from_alpha(1.3))).item() == pytest.approx(1.3, abs=1e-6)
    pen = AdaptiveRobust(alpha_init=1.0, scale=0.5)
    pen(torch.randn(2, 1, 8, 8)).mean().backward()
    # Barron: rho is monotonic in alpha, so the paper's loss (rho alone) pushes alpha down
    assert pen.alpha_latent.grad.item() > 0


def test_robust_bad_scale_is_a_clear_error():
    with pytest.raises(Exception, match="scale c must be > 0"):
        rho_safe(X, 1.0, scale=0.0)
    with pytest.raises(Exception, match="initial alpha"):
        AdaptiveRobust(alpha_init=2.5)


# --- L1, Charbonnier, SSIM ------------------------------------------------------


def test_l1_and_charbonnier_known_values_and_mask():
    a = torch.zeros(1, 1, 4, 4)
    b = torch.full((1, 1, 4, 4), 0.25)
    b[..., 2:] = 1.0  # right half differs by 1
    mask = torch.zeros(1, 1, 4, 4)
    mask[..., :2] = 1
    assert l1_distance(a, b).item() == pytest.approx(0.625)
    assert l1_distance(a, b, mask).item() == pytest.approx(0.25)
    c = torch.full((1, 1, 4, 4), 0.3)
    # ((0.3^2 + 0.4^2))^0.5 = 0.5
    assert charbonnier_distance(a, c, alpha=0.5, eps=0.4).item() == pytest.approx(0.5, abs=1e-6)
    assert l1_distance(a, b, torch.zeros_like(mask)).item() == 0.0  # empty mask: 0, never NaN


def test_ssim_of_image_with_itself_is_one():
    a = torch.rand(2, 3, 40, 40, dtype=torch.float64)
    assert torch.allclose(ssim_map(a, a), torch.ones_like(a))
    assert ssim_distance(a, a).item() == pytest.approx(0.0, abs=1e-12)


def test_ssim_matches_skimage():
    rng = np.random.default_rng(3)
    a = cv2.GaussianBlur(rng.uniform(size=(48, 48)), (0, 0), 1.5)
    b = np.clip(a + rng.normal(0, 0.05, a.shape), 0, 1)
    ref = structural_similarity(a, b, data_range=1.0, gaussian_weights=True, sigma=1.5, use_sample_covariance=False)
    ta, tb = (torch.from_numpy(v)[None, None] for v in (a, b))
    ours = ssim_map(ta, tb, padding="valid").mean().item()  # skimage averages full windows only
    assert ours == pytest.approx(ref, abs=1e-6)


# --- transforms ---------------------------------------------------------------


def test_grey_and_high_pass_known_values():
    red = torch.zeros(1, 3, 16, 16)
    red[:, 0] = 1
    assert torch.allclose(grey(red), torch.full((1, 1, 16, 16), 0.299))
    assert torch.allclose(high_pass(torch.full((1, 1, 32, 32), 0.7)), torch.zeros(1, 1, 32, 32), atol=1e-6)
    ramp = torch.linspace(0, 1, 32).repeat(32, 1)[None, None]
    assert high_pass(ramp)[..., 8:-8, 8:-8].abs().max() < 1e-5  # a linear ramp has no high frequencies


@pytest.mark.parametrize("block", [3, 5])
def test_harris_and_shi_tomasi_match_opencv(block):
    rng = np.random.default_rng(1)
    img = cv2.GaussianBlur(rng.uniform(size=(40, 44)).astype(np.float32), (0, 0), 1.0)
    t = torch.from_numpy(img)[None, None]
    np.testing.assert_allclose(
        harris_response(t, block=block, k=0.04)[0, 0].numpy(), cv2.cornerHarris(img, block, 3, 0.04), rtol=1e-3, atol=1e-9
    )
    np.testing.assert_allclose(
        shi_tomasi_response(t, block=block)[0, 0].numpy(), cv2.cornerMinEigenVal(img, block, 3), rtol=1e-3, atol=1e-7
    )


def test_cornerness_peaks_at_a_corner():
    img = torch.zeros(1, 1, 32, 32)
    img[..., 16:, 16:] = 1.0  # one corner at (16, 16)
    c = TRANSFORMS.get("C").fn(img)[0, 0]
    y, x = np.unravel_index(int(c.argmax()), c.shape)
    assert abs(y - 15.5) <= 1.5 and abs(x - 15.5) <= 1.5
    assert c.max().item() == pytest.approx(1.0)


# --- every distance on every transform: gradients flow ----------------------------


@pytest.mark.parametrize("dist", DISTANCES.names())
@pytest.mark.parametrize("transform", ["I", "G", "Z(I)", "C(I)", "Z(G)"])
def test_gradients_flow_through_every_distance_and_transform(dist, transform):
    torch.manual_seed(0)
    loss = parse_loss(f"{dist}({transform})")
    a = torch.rand(2, 3, 32, 32, requires_grad=True)
    b = torch.rand(2, 3, 32, 32)
    mask = torch.ones(2, 1, 32, 32)
    mask[..., :4] = 0
    value = loss(a, b, mask)
    value.backward()
    assert torch.isfinite(value) and value.item() > 0
    assert torch.isfinite(a.grad).all() and a.grad.abs().sum() > 0
    assert a.grad[..., :2].abs().max() == 0  # masked (and eroded) pixels get no gradient
    assert loss(b, b, mask).item() == pytest.approx(0.0, abs=1e-5) or dist in ("Chab", "Robust") and loss(b, b).item() < value.item()


# --- the shorthand parser ---------------------------------------------------------


@pytest.mark.parametrize(
    "text, canonical",
    [
        ("SSIM(I) + 0.1*L1(C(I))", "SSIM(I) + 0.1*L1(C(I))"),
        ("Robust(I, C(I))", "Robust(I, C(I))"),
        ("D_SSIM(I) + 5.0 D_L1(Z(I))", "SSIM(I) + 5*L1(Z(I))"),
        ("  Chab(G)-0.5*L1(Z(G)) ", "Chab(G) - 0.5*L1(Z(G))"),
        ("1e-1*L1(I)", "0.1*L1(I)"),
    ],
)
def test_shorthand_round_trip(text, canonical):
    loss = parse_loss(text)
    assert str(loss) == canonical
    assert str(parse_loss(str(loss))) == canonical


def test_shorthand_weights_are_lagrange_multipliers():
    a, b = torch.rand(1, 1, 24, 24), torch.rand(1, 1, 24, 24)
    combo = parse_loss("L1(I) + 0.1*Chab(I)")(a, b)
    assert combo.item() == pytest.approx(l1_distance(a, b).item() + 0.1 * charbonnier_distance(a, b).item(), rel=1e-6)
    assert len(parse_loss("Robust(I, C(I))").distances[0]) == 2  # one learnable alpha per transform


@pytest.mark.parametrize(
    "bad, where",
    [
        ("SSIM(I) + 0.1*L1(C(I)", "expected ')'"),
        ("SSIM(X)", "expected a transform"),
        ("Foo(I)", "unknown distance"),
        ("SSIM(I) +", "expected a distance name"),
        ("SSIM(C)", "needs an argument"),
        ("SSIM(I) SSIM(I)", "expected '+', '-' or the end"),
        ("SSIM(I) & L1(I)", "unexpected character"),
        ("", "empty loss"),
    ],
)
def test_shorthand_malformed_is_a_clear_error(bad, where):
    with pytest.raises(LossSpecError, match=re.escape(where)):
        parse_loss(bad)


def test_parse_transform():
    assert str(parse_transform("C(Z(I))")) == "C(Z(I))"
    assert parse_transform("Z(I)").support == 7


# --- supervised and compression ------------------------------------------------------


def test_supervised_l2_known_value_and_block_weights():
    truth = torch.zeros(2, 3)
    final = torch.tensor([[0.3, 0.4, 0.0], [0.0, 0.0, 1.0]])
    early = torch.ones(2, 3)
    assert supervised_loss(final, truth).item() == pytest.approx(0.75)  # mean of 0.5 and 1.0
    assert supervised_loss([early, final], truth).item() == pytest.approx(0.75)  # default: final block only
    both = supervised_loss([early, final], truth, block_weights=[0.5, 1.0]).item()
    assert both == pytest.approx(0.75 + 0.5 * np.sqrt(3), rel=1e-6)
    with pytest.raises(Exception, match="2 block weights for 1"):
        supervised_loss([final], truth, block_weights=[1, 1])


def test_projection_and_distillation_losses():
    truth = torch.zeros(1, 3)
    teacher = torch.tensor([[0.3, 0.4, 0.0]], requires_grad=True)  # |.| = 0.5
    student = torch.tensor([[0.0, 0.0, 1.0]], requires_grad=True)  # |.| = 1, |s - t| = sqrt(1.25)
    value = projection_loss(truth, teacher, student)
    assert value.item() == pytest.approx(0.5 + 1.0 + 0.1 * np.sqrt(1.25), rel=1e-6)
    value.backward()
    np.testing.assert_allclose(teacher.grad.numpy(), [[0.6, 0.8, 0.0]], atol=1e-6)  # only lambda_1's term
    student.grad = None
    teacher.grad = None
    distillation_loss(teacher, student).backward()
    assert teacher.grad is None and student.grad.abs().sum() > 0


# --- self-supervised warp loss ---------------------------------------------------------


def _pair(seed: int, h: np.ndarray):
    img = procedural_image(seed, 420)
    p1, p2, h = sample_pair(img, np.random.default_rng(seed), PairConfig(), h=h)
    to_t = lambda p: torch.from_numpy(cv2.cvtColor(p, cv2.COLOR_RGB2GRAY)).float()[None, None] / 255  # noqa: E731
    return to_t(p1), to_t(p2), torch.tensor(h, dtype=torch.float32)[None]


def test_warping_p1_by_the_true_label_reproduces_p2():
    p1, p2, h = _pair(5, np.array([0.15, 0.12, -0.1]))
    warped, valid = warp_patch(p1, h)
    assert valid.mean() > 0.3
    err_true = l1_distance(warped, p2, valid).item()
    warped0, valid0 = warp_patch(p1, torch.zeros_like(h))
    assert err_true < 0.02 < l1_distance(warped0, p2, valid0).item()


def test_self_supervised_descent_recovers_the_label():
    # descending the loss from the identity needs a basin wider than the motion: blur the texture
    p1, p2, h_true = _pair(11, np.array([0.06, 0.05, -0.04]))
    x = separable_filter(torch.cat([p1, p2], dim=1), gaussian_kernel1d(3.0, 9), "reflect")
    loss = SelfSupervisedLoss("SSIM(I)")
    h = torch.zeros(1, 3, requires_grad=True)
    opt = torch.optim.Adam([h], lr=0.01)
    first = loss(x, h).item()
    for _ in range(150):
        opt.zero_grad()
        value = loss(x, [h * 0, h])  # the list of block predictions, final one used
        value.backward()
        opt.step()
    assert value.item() < 0.5 * first
    e_scale = abs(h[0, 0] - h_true[0, 0]).item() * 90.5
    e_trans = 64 * torch.linalg.norm(h[0, 1:] - h_true[0, 1:]).item()
    assert e_scale < 1.0 and e_trans < 1.0  # paper px; the identity errs by 5.4 and 4.1


def test_range_penalty_and_symmetric_loss():
    from prgflow.losses.selfsupervised import range_penalty

    h = torch.tensor([[0.35, -0.1, 0.5], [0.0, 0.0, 0.0]])
    # only row 0 leaves +-(0.25, 0.2, 0.2): (0.10 + 0 + 0.30) / 2 rows
    assert range_penalty(h, (0.25, 0.2, 0.2)).item() == pytest.approx(0.2)
    p1, p2, h_true = _pair(5, np.array([0.1, 0.08, -0.06]))
    x = torch.cat([p1, p2], dim=1)
    sym = SelfSupervisedLoss("L1(I)", symmetric=True, blur_sigmas=(0.0, 2.0), range_bound=(0.25, 0.2, 0.2), range_weight=1.0)
    assert sym(x, h_true).item() < 0.02 < sym(x, torch.zeros_like(h_true)).item()
    with pytest.raises(Exception, match="blur_sigmas"):
        SelfSupervisedLoss("L1(I)", blur_sigmas=())
