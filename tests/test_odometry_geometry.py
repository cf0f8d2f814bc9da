"""De-rotation, metric velocity, altimeter gating, dead-reckoning: known truth on a rendered plane."""

import cv2
import numpy as np
import pytest

from prgflow.data.procedural import procedural_image
from prgflow.errors import InputError
from prgflow.odometry.altimeter import AltimeterConfig, altitude_at, gate_ranges
from prgflow.odometry.deadreckon import body_displacements, hold_failures, integrate
from prgflow.odometry.derotate import (
    PatchGeometry,
    derotated_patch_maps,
    extract_patch,
    frame_from_patch,
    pyramid,
    relative_rotation,
)
from prgflow.odometry.oracle import fit_pseudo_similarity
from prgflow.odometry.quaternion import quat_from_axis_angle, quat_to_matrix
from prgflow.odometry.refine import rederotate_warps
from prgflow.odometry.velocity import depth_along_axis, displacement_from_warp, warp_from_displacement

F = 2058.0
K = np.array([[F, 0, 319.5], [0, F, 239.5], [0, 0, 1.0]])
# camera looking down: x_C = -y_W... any proper rotation with z_C = -z_W
W_R_C_LEVEL = np.array([[0.0, -1, 0], [-1, 0, 0], [0, 0, -1]])
TEX_M_PER_PX = 0.002  # 1 m texture of 500 px centred on the origin


@pytest.fixture(scope="module")
def texture():
    return cv2.cvtColor(procedural_image(7, 500), cv2.COLOR_RGB2GRAY)


def render(texture, W_R_C, c_W):
    """Frame of the floor z = 0 seen from ``c_W`` (x ~ K [r1 r2 t] [X Y 1], H&Z eq. 8.1 with Z = 0)."""
    C_R_W = W_R_C.T
    t = -C_R_W @ c_W
    H_img_world = K @ np.column_stack([C_R_W[:, 0], C_R_W[:, 1], t])
    n = texture.shape[0]
    world_from_tex = np.array([[TEX_M_PER_PX, 0, -0.5 * n * TEX_M_PER_PX], [0, TEX_M_PER_PX, -0.5 * n * TEX_M_PER_PX], [0, 0, 1]])
    return cv2.warpPerspective(texture, H_img_world @ world_from_tex, (640, 480), flags=cv2.INTER_LINEAR)


def tilt(axis, deg):
    return quat_to_matrix(quat_from_axis_angle(np.asarray(axis, float), np.radians(deg)))


def test_derotation_undoes_a_pure_rotation(texture):
    geom = PatchGeometry()
    c = np.array([0.0, 0.0, 1.0])
    W_R_C0 = tilt([1, 0.5, 0], 2.0) @ W_R_C_LEVEL
    W_R_C1 = tilt([0, 1, 0.3], -1.5) @ W_R_C_LEVEL
    f0, f1 = render(texture, W_R_C0, c), render(texture, W_R_C1, c)
    M1, M2 = derotated_patch_maps(K, relative_rotation(W_R_C0, W_R_C1), geom)
    p1 = extract_patch(pyramid(f0, geom.levels), M1, geom).astype(float)
    p2 = extract_patch(pyramid(f1, geom.levels), M2, geom).astype(float)
    raw = extract_patch(pyramid(f0, geom.levels), frame_from_patch(K, geom), geom).astype(float)
    err, err_raw = np.abs(p1 - p2).mean(), np.abs(raw - p2).mean()
    assert err < 0.15 * err_raw and err < 3.0


def test_pure_translation_gives_the_predicted_warp(texture):
    """Camera moves by a known d: the flow predicted by velocity.py matches the rendered images."""
    geom = PatchGeometry()
    W_R_C = W_R_C_LEVEL
    c0, c1 = np.array([0.0, 0.0, 1.0]), np.array([0.012, -0.02, 0.97])
    d_C = W_R_C.T @ (c1 - c0)  # displacement in frame-1 camera coordinates
    h = warp_from_displacement(d_C[None], K, np.array([c1[2]]), geom.downscale)[0]
    # measure the warp between the patches from the rendered images themselves (phase correlation)
    M1, M2 = derotated_patch_maps(K, np.eye(3), geom)
    p1 = extract_patch(pyramid(render(texture, W_R_C, c0), 1), M1, geom).astype(np.float32)
    p2 = extract_patch(pyramid(render(texture, W_R_C, c1), 1), M2, geom).astype(np.float32)
    # undo the predicted zoom first, so phase correlation sees a shift only
    zoom = cv2.getRotationMatrix2D((63.5, 63.5), 0, 1 + h[0])
    window = cv2.createHanningWindow((128, 128), cv2.CV_32F)
    (sx, sy), _ = cv2.phaseCorrelate(cv2.warpAffine(p1, zoom, (128, 128)), p2, window)
    assert h[0] == pytest.approx(1.0 / 0.97 - 1, rel=1e-9)
    assert (sx / 150, sy / 150) == pytest.approx((h[1], h[2]), abs=0.6 / 150)
    back = displacement_from_warp(h[None], K, np.array([0.97]), geom.downscale)[0]
    np.testing.assert_allclose(back, d_C, atol=1e-12)


def test_rederotation_matches_recutting():
    """Composing a de-rotation change onto a warp equals the warp of re-cut patches (oracle geometry)."""
    geom = PatchGeometry()
    R_old, R_new = tilt([1, 0, 0], 0.8), tilt([0.2, 1, 0], -0.5)
    h_old = np.array([[0.01, 0.05, -0.03]])
    h_new = rederotate_warps(h_old, K, geom, R_old[None], R_new[None])[0]
    # truth: a patch-1 pixel q of the new cut sits at old-cut pixel A^-1 H_old H_new^-1 A q
    grid = np.stack(np.meshgrid(np.linspace(0, 127, 7), np.linspace(0, 127, 7)), -1).reshape(-1, 2)
    M1_old, _ = derotated_patch_maps(K, R_old, geom)
    M1_new, _ = derotated_patch_maps(K, R_new, geom)
    q = np.column_stack([grid, np.ones(len(grid))]).T
    p_old = np.linalg.inv(M1_old) @ M1_new @ q
    p_old = (p_old[:2] / p_old[2]).T - 63.5
    p2 = (1 + h_old[0, 0]) * p_old + 150 * h_old[0, 1:]
    # the two projections onto the pseudo-similarity differ only by the small perspective part (< 0.05 paper px)
    np.testing.assert_allclose(h_new, fit_pseudo_similarity(grid - 63.5, p2), atol=5e-4)
    assert np.abs(h_new - h_old[0]).max() > 0.02  # and the correction itself is not small


def test_depth_from_range_on_a_tilted_vehicle():
    W_R_B = tilt([1, 0, 0], 10.0)
    W_R_C = W_R_B @ np.array([[0.0, -1, 0], [-1, 0, 0], [0, 0, -1]])
    h_body = 1.5
    r = h_body / np.cos(np.radians(10))
    assert depth_along_axis(np.array(r), W_R_B, W_R_C) == pytest.approx(h_body / np.cos(np.radians(10)))
    with pytest.raises(InputError, match="look down"):
        depth_along_axis(np.array(1.0), np.eye(3), np.eye(3))


def test_altimeter_gating():
    t = np.arange(0, 2, 0.02)
    r = 1.0 + 0.2 * t
    r[10] = np.nan  # dropout
    r[20] = 0.05  # blind zone
    r[30] = 1.9  # spike
    r[60:] = np.nan  # long dropout from t = 1.2 s
    ok = gate_ranges(t, r)
    assert not ok[[10, 20, 30]].any() and ok[:10].all() and ok[40:60].all()
    alt, known = altitude_at(np.array([0.2, 0.6, 1.5, 1.9]), t, r, AltimeterConfig(max_hold_s=0.5))
    np.testing.assert_allclose(alt[:3], 1.0 + 0.2 * np.array([0.2, 0.6, 1.18]), atol=1e-9)
    assert known.tolist() == [True, True, True, False]
    with pytest.raises(InputError, match="matching"):
        gate_ranges(t, r[:5])


def test_dead_reckoning_and_failure_hold():
    d = np.array([[0.1, 0, 0], [np.nan, np.nan, np.nan], [0, 0.1, 0]])
    held, failed = hold_failures(d, np.array([0.5, 0.5, 0.5]))
    assert failed.tolist() == [False, True, False]
    np.testing.assert_allclose(integrate(held, np.zeros(3))[-1], [0.2, 0.1, 0])
    # a body that only rotates moves its camera by the lever arm, not its origin
    R0, R1 = np.eye(3), tilt([0, 0, 1], 30)
    B_t_C = np.array([0.1, 0, 0])
    d_W = (R1 - R0) @ B_t_C  # camera centre displacement in the world
    d_C = (R1 @ W_R_C_LEVEL).T @ d_W
    out = body_displacements(d_C[None], (R1 @ W_R_C_LEVEL)[None], R0[None], R1[None], B_t_C)
    np.testing.assert_allclose(out, 0, atol=1e-12)
