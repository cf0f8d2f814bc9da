"""The whole odometry chain on simulated flights, and the flow-estimator registry."""

import cv2
import numpy as np
import pytest

from prgflow.data.procedural import procedural_image
from prgflow.errors import ConfigError, RegistryError
from prgflow.odometry import PipelineConfig, build_flow_estimator, run_odometry
from prgflow.odometry.px4flow import PX4FlowMatcher
from prgflow.simulation import flight as simulation
from prgflow.trajectory import ground_truth_at, trajectory_errors


@pytest.fixture(scope="module")
def flight():
    return simulation.simulate_flight("figure8", seed=1, duration=8.0)


def _rmse(log, res, alignment="posyaw"):
    gt = ground_truth_at(res.t, log.gt_t, log.gt_pos)
    return trajectory_errors(res.pos, gt, alignment)[0]


def test_oracle_tracks_ground_truth(flight):
    """Perfect flow through the real chain (estimated attitude, gated sonar): a few cm, so frames/signs/scales are right."""
    res = run_odometry(flight, build_flow_estimator("oracle", flight), PipelineConfig())
    err = _rmse(flight, res)
    assert err.length_m > 1.5
    assert err.rmse_m < 0.03
    # without de-rotation the oracle's warps carry the rotational flow, read as motion
    no_derot = run_odometry(flight, build_flow_estimator("oracle", flight), PipelineConfig(derotate=False))
    assert np.abs(no_derot.warps - res.warps).max() > 0.01
    assert _rmse(flight, no_derot).rmse_m > 2 * err.rmse_m
    assert res.frames == len(flight) - (len(flight) - 1) % 4


def test_refinement_fixes_the_multirotor_tilt_bias(flight):
    plain = run_odometry(flight, build_flow_estimator("oracle", flight), PipelineConfig(refine_passes=0))
    refined = run_odometry(flight, build_flow_estimator("oracle", flight), PipelineConfig(refine_passes=2))
    assert _rmse(flight, refined).rmse_m < _rmse(flight, plain).rmse_m


def test_px4flow_recovers_a_known_shift():
    img = cv2.cvtColor(procedural_image(3, 300), cv2.COLOR_RGB2GRAY)
    shift = (7.0, -4.0)  # patch px
    M = np.float32([[1, 0, shift[0]], [0, 1, shift[1]]])
    warped = cv2.warpAffine(img, M, (300, 300), flags=cv2.INTER_LINEAR)
    p1, p2 = img[86:214, 86:214], warped[86:214, 86:214]
    h = PX4FlowMatcher().estimate(p1, p2)
    assert h[0] == 0.0
    assert h[1:] * 150 == pytest.approx(shift, abs=0.5)
    flat = np.full((128, 128), 120, np.uint8)
    assert np.isnan(PX4FlowMatcher().estimate(flat, flat)).all()  # no texture -> no estimate, never zeros


def test_px4flow_pipeline_tracks_roughly(flight):
    res = run_odometry(flight, build_flow_estimator("px4flow", flight), PipelineConfig())
    assert res.altitude_known.all() and _rmse(flight, res).rmse_pct_of_length < 3


def test_unknown_estimator_lists_the_available_ones():
    with pytest.raises(RegistryError, match="px4flow"):
        build_flow_estimator("no-such-estimator")
    with pytest.raises(ConfigError, match="every"):
        PipelineConfig(every=0)
