"""``prgflow odometry PATH``: visual-inertial odometry on a recorded log (EuRoC/ASL folder or ROS bag).

Loads the log (``prgflow.simulation.open_log``), runs
``prgflow.odometry.pipeline.run_odometry`` and writes the estimate (and the
ground truth, when the log has it) as TUM files, plus an optional JSON summary.
``--fusion eskf`` fuses the flow with the IMU and the altimeter
(:mod:`prgflow.odometry.fusion`) instead of dead-reckoning it.
``--on-bad-imu``, ``--on-bad-range`` and ``--on-bad-frame`` choose what a
damaged log gets (:mod:`prgflow.logpolicy`): refused by default, or repaired
with what was affected counted in the output and the JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

import numpy as np

from prgflow.cli.options import add_json_option, write_json_result
from prgflow.errors import ConfigError, InputError
from prgflow.flightlog import FlightLog
from prgflow.io_utils import ensure_writable_dir
from prgflow.logpolicy import POLICIES, LogPolicy
from prgflow.odometry.flow_estimators import DEFAULT_ESTIMATOR
from prgflow.odometry.fusion import FUSIONS, FusionConfig
from prgflow.simulation import BagTopics, open_log


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "odometry",
        help="run the odometry pipeline on a EuRoC/ASL folder or a ROS 1/ROS 2 bag",
        description="PATH is a EuRoC/ASL folder (mav0/cam0/...), a ROS 1 .bag file or a ROS 2 bag folder. "
        "Bags need the topic flags; EuRoC folders ignore them.",
    )
    p.add_argument("path", metavar="PATH")
    p.add_argument("--image-topic", default="/camera/image_raw", help="sensor_msgs/Image or CompressedImage topic")
    p.add_argument("--imu-topic", default="/imu", help="sensor_msgs/Imu topic")
    p.add_argument("--range-topic", default=None, help="sensor_msgs/Range topic (sonar / single-beam lidar)")
    p.add_argument("--mag-topic", default=None, help="sensor_msgs/MagneticField topic")
    p.add_argument("--camera-info-topic", default=None, help="sensor_msgs/CameraInfo topic giving K")
    p.add_argument("--diag-fov", type=float, default=None, metavar="DEG",
                   help="diagonal field of view (deg) giving K when a bag has no camera info (paper camera: 22)")
    p.add_argument("--estimator", default=DEFAULT_ESTIMATOR,
                   help=f"flow estimator (default {DEFAULT_ESTIMATOR}): a pretrained network, NAME+lk, a classical baseline, px4flow")
    p.add_argument("--every", type=int, default=4, help="frames between estimator calls (paper: 4)")
    p.add_argument("--fusion", default="none", choices=FUSIONS,
                   help="none: dead-reckoning (paper, default); eskf: Kalman filter of IMU, flow and altimeter (docs/fusion.md)")
    p.add_argument("--fusion-config", default=None, metavar="JSON",
                   help="noise model of --fusion eskf: a JSON object of FusionConfig fields (your IMU, attitude, range sensor)")
    add_policy_arguments(p)
    p.add_argument("--out", default=None, metavar="DIR", help="write DIR/estimate.tum (and DIR/groundtruth.tum)")
    add_json_option(p, "a summary (counts, errors, what was repaired)")
    p.set_defaults(func=run)


POLICY_HELP = {
    "imu": "IMU / magnetometer with NaN samples, garbage or cut lines, stamps out of order, gaps over 0.1 s, or not "
           "covering the camera's time span: refuse (default: one-line error) or skip (drop the bad samples, bridge the "
           "gaps, drop the frames the IMU does not cover)",
    "range": "used frames more than 0.5 s from a valid range reading (a NaN run, a range log shorter than the flight; "
             "shorter dropouts are always interpolated), garbage lines: refuse (default), hold (keep the last valid "
             "height) or skip (no height there: the flow's zoom carries it)",
    "frame": "camera frames missing, unreadable, truncated or of another size, garbage lines in the frame list: "
             "refuse (default) or skip (leave them out; pairs form over the remaining frames)",
}


def add_policy_arguments(p: argparse.ArgumentParser) -> None:
    """``--on-bad-imu``, ``--on-bad-range``, ``--on-bad-frame`` (docs/odometry.md, prgflow.logpolicy)."""
    for sensor, choices in POLICIES.items():
        p.add_argument(f"--on-bad-{sensor}", default=choices[0], choices=choices, help=POLICY_HELP[sensor])


def policy_from_args(args: argparse.Namespace) -> LogPolicy:
    return LogPolicy(imu=args.on_bad_imu, range=args.on_bad_range, frame=args.on_bad_frame)


def issues_line(issues: dict) -> str:
    """``imu: 3 samples dropped; frame: 2 frames skipped`` (empty when nothing was affected)."""
    return "; ".join(f"{sensor}: " + ", ".join(f"{n} {what.replace('_', ' ')}" for what, n in counts.items())
                     for sensor, counts in issues.items())


def load_log(args: argparse.Namespace) -> FlightLog:
    """The log named by ``args`` (EuRoC folders ignore the topic flags)."""
    if args.diag_fov is not None and args.camera_info_topic:
        raise InputError("give either --camera-info-topic or --diag-fov, not both")
    if args.diag_fov is not None and not 0 < args.diag_fov < 180:
        raise InputError(f"--diag-fov must lie in (0, 180) degrees, got {args.diag_fov}")
    topics = BagTopics(image=args.image_topic, imu=args.imu_topic, range=args.range_topic, mag=args.mag_topic,
                       camera_info=args.camera_info_topic, diag_fov_deg=args.diag_fov)
    return open_log(args.path, topics, policy_from_args(args))


def load_fusion_config(path: str | None) -> FusionConfig:
    """``FusionConfig`` from a JSON object of its fields (``None``: the defaults)."""
    if path is None:
        return FusionConfig()
    if not os.path.isfile(path):
        raise ConfigError(f"--fusion-config {path}: no such file; give the path of a JSON file holding an object of "
                          "FusionConfig fields, e.g. {\"altimeter_sigma\": 0.05}")
    try:
        with open(path, encoding="utf-8") as fh:
            values = json.load(fh)
    except (OSError, ValueError) as err:  # ValueError: not JSON, or not text at all
        why = err.strerror if isinstance(err, OSError) and err.strerror else str(err).splitlines()[0]
        raise ConfigError(f"--fusion-config {path}: cannot read it as JSON ({why}); give a JSON object of FusionConfig fields") from None
    return FusionConfig.from_dict(values)


def _write_tum(path: str, t: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> None:
    from prgflow.trajectory.tum import Trajectory, write_tum

    write_tum(path, Trajectory(t=t, pos=pos, quat=quat))


def run(args: argparse.Namespace) -> int:
    from prgflow.odometry.flow_estimators import build_flow_estimator
    from prgflow.odometry.pipeline import PipelineConfig, run_odometry

    if args.out:  # output paths and options first: a bad one must not cost the run (--json: checked by prgflow.cli.main)
        ensure_writable_dir(args.out, "--out")
    config = PipelineConfig(every=args.every, fusion=args.fusion, fusion_config=load_fusion_config(args.fusion_config),
                            policy=policy_from_args(args))
    log = load_log(args)
    estimator = build_flow_estimator(args.estimator, log)
    result = run_odometry(log, estimator, config)
    summary = {"log": log.name, "path": args.path, "estimator": args.estimator, "every": args.every, "fusion": args.fusion,
               "frames": result.frames, "poses": len(result.t), "failed_pairs": int(np.sum(result.failed)),
               "frames_per_s": result.frames_per_s, "policy": dataclasses.asdict(config.policy),
               "sensor_issues": result.issues}
    if result.fusion is not None:
        f = result.fusion
        summary["fusion_config"] = dataclasses.asdict(config.fusion_config)
        summary["fusion_pairs"] = {"used": int(f.vis_used.sum()), "rejected": int(f.vis_rejected.sum()),
                                   "skipped": int(f.vis_skipped.sum()), "resets": f.resets}
    if log.gt_t is not None:
        from prgflow.trajectory.errors import ground_truth_at, trajectory_errors

        gt = ground_truth_at(result.t, log.gt_t, log.gt_pos)
        ok = np.all(np.isfinite(gt), axis=1) & np.all(np.isfinite(result.pos), axis=1)
        errors, _al = trajectory_errors(result.pos[ok], gt[ok], "posyaw")
        summary["errors_posyaw"] = errors.as_dict()
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        _write_tum(os.path.join(args.out, "estimate.tum"), result.t, result.pos, result.quat)
        if log.gt_t is not None:
            _write_tum(os.path.join(args.out, "groundtruth.tum"), log.gt_t, log.gt_pos, log.gt_quat)
    write_json_result(args.json, summary)
    line = f"{log.name}: {len(result.t)} poses from {result.frames} frames with {args.estimator}"
    if result.fusion is not None:
        p = summary["fusion_pairs"]
        line += f" + {args.fusion} ({p['rejected']} pairs gated out, {p['skipped']} skipped)"
    if "errors_posyaw" in summary:
        e = summary["errors_posyaw"]
        line += f"; RMSE {e['rmse_m']:.3f} m over {e['length_m']:.2f} m (position+yaw alignment)"
    print(line)
    if result.issues:
        print(f"damaged log repaired as asked: {issues_line(result.issues)}")
    return 0
