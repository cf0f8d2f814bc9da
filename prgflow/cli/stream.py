"""``prgflow stream``: fly (or read) a flight, run the odometry, send its flow to an autopilot as a PX4Flow would.

Every frame pair becomes one MAVLink ``OPTICAL_FLOW_RAD`` (integrated flow and
gyro in rad, quality 0-255 from the confidence, distance from the altimeter),
plus a HEARTBEAT a second, over the link given with ``--mavlink`` (e.g.
``udpout:127.0.0.1:14550``).  The odometry runs first, then its result is
replayed at the log's pace (``--rate realtime``) or as fast as possible
(``--rate max``).  Fields, conventions and autopilot setup: docs/mavlink.md.

Thin layer: arguments -> :func:`run_odometry` ->
:func:`prgflow.autopilot.optical_flow_rad_fields` ->
:func:`prgflow.autopilot.mavlink_out.stream`.
"""

from __future__ import annotations

import argparse
import csv
import io
import os

import numpy as np

from prgflow.autopilot.mavlink_out import (
    MAV_COMP_ID_PERIPHERAL,
    RATES,
    Address,
    StreamStats,
    open_link,
    parse_address,
    stream,
)
from prgflow.autopilot.optical_flow_rad import (
    OpticalFlowRad,
    distance_sensor_fields,
    optical_flow_rad_fields,
    px4_flow_rotation,
    sensor_yaw_in_body_frd,
)
from prgflow.cli.odometry import add_policy_arguments, policy_from_args
from prgflow.cli.options import add_json_option, check_outputs, nonneg_int, positive_float, positive_int, write_json_result
from prgflow.errors import ConfigError, InputError
from prgflow.flightlog import FlightLog
from prgflow.io_utils import write_text_atomic
from prgflow.odometry.derotate import PatchGeometry
from prgflow.odometry.flow_estimators import DEFAULT_ESTIMATOR, FlowEstimator, build_flow_estimator
from prgflow.odometry.fly import TRAJECTORIES, torch_threads
from prgflow.odometry.pipeline import PipelineConfig, run_odometry


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "stream", help="send the odometry's flow to an autopilot as MAVLink OPTICAL_FLOW_RAD (like a PX4Flow board)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--mavlink", required=True, metavar="SCHEME:HOST:PORT",
                   help="where to send: udpout:HOST:PORT (e.g. udpout:127.0.0.1:14550), udpin:/udp: (listen), tcp:, tcpin:")
    p.add_argument("--trajectory", default="circle", choices=TRAJECTORIES, help="simulated shape (default circle)")
    p.add_argument("--log", metavar="PATH", help="read a EuRoC/ASL flight folder instead of simulating")
    p.add_argument("--estimator", default=DEFAULT_ESTIMATOR, metavar="NAME",
                   help=f"flow estimator (default {DEFAULT_ESTIMATOR}; px4flow, oracle, a baseline or a network)")
    p.add_argument("--every", type=positive_int, default=4, help="frames between estimates = one message per this many frames (default 4)")
    p.add_argument("--camera-noise", action="store_true", help="simulate camera noise (blur, noise, exposure)")
    p.add_argument("--threads", type=positive_int, default=1, help="PyTorch threads for the network (default 1)")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--duration", type=positive_float, default=None, help="cut the simulated flight to this many seconds")
    p.add_argument("--rate", default="realtime", choices=RATES, help="pace at the log's time (default) or send as fast as possible")
    p.add_argument("--csv", metavar="PATH", help="also write the sent OPTICAL_FLOW_RAD fields, one row per message")
    p.add_argument("--distance-sensor", action="store_true",
                   help="also send the gated altimeter as DISTANCE_SENSOR (PX4 takes a MAVLink flow sensor's range from it)")
    add_policy_arguments(p)
    p.add_argument("--sensor-id", type=int, default=0, help="sensor_id field (default 0)")
    p.add_argument("--system-id", type=int, default=1, help="MAVLink system id to send as (default 1: the vehicle's)")
    p.add_argument("--component-id", type=int, default=MAV_COMP_ID_PERIPHERAL,
                   help=f"MAVLink component id (default {MAV_COMP_ID_PERIPHERAL}, MAV_COMP_ID_PERIPHERAL)")
    add_json_option(p, "what was sent: message counts, timing, the flight and the estimator")
    p.set_defaults(func=run)


def _flight(args: argparse.Namespace):
    if args.log:
        from prgflow.simulation import read_euroc

        return read_euroc(args.log, policy_from_args(args))
    from prgflow.simulation import simulate_flight

    return simulate_flight(args.trajectory, seed=args.seed, camera_noise=args.camera_noise, duration=args.duration)


def check_options(args: argparse.Namespace) -> None:
    """Ids in range, the log folder present, ``--csv`` writable: all before the flight is simulated or read."""
    for name, v, lo in (("--system-id", args.system_id, 1), ("--component-id", args.component_id, 1), ("--sensor-id", args.sensor_id, 0)):
        if not lo <= v <= 255:
            raise ConfigError(f"{name} must be {lo}-255, got {v}")
    if args.log is not None:
        if not os.path.isdir(args.log):
            raise InputError(f"--log {args.log}: no such folder; give a EuRoC/ASL flight folder (one holding mav0/)")
        if args.duration is not None:
            raise InputError("--duration cuts a simulated flight; it does not apply to --log (cut the log itself)")
    check_outputs(args, files=("csv", "json"))


def fields_csv(flow: OpticalFlowRad) -> str:
    """The messages as CSV text: a header of MAVLink field names, one row per message (float64 values)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=OpticalFlowRad.field_names(), lineterminator="\n")
    w.writeheader()
    w.writerows(flow.records())
    return buf.getvalue()


def run(args: argparse.Namespace) -> int:
    check_options(args)  # fail fast, before anything is simulated
    address = parse_address(args.mavlink)
    config = PipelineConfig(every=args.every, geometry=PatchGeometry(), policy=policy_from_args(args))
    estimator = build_flow_estimator(args.estimator, None, args.threads) if args.estimator != "oracle" else None
    log = _flight(args)
    estimator = estimator or build_flow_estimator(args.estimator, log, args.threads)
    conn = open_link(address, args.system_id, args.component_id)  # a refused TCP link fails before the long part
    try:
        with torch_threads(args.threads):
            stats, flight = _odometry_and_stream(args, log, estimator, config, conn, address)
    finally:
        conn.close()
    print(stats.summary())
    if args.csv:
        print(f"fields written to {args.csv}")
    write_json_result(args.json, stream_result(args, address, stats, flight))
    return 0


def stream_result(args: argparse.Namespace, address: Address, stats: StreamStats, flight: dict) -> dict:
    """What ``--json`` holds: the messages sent by kind, the timing of the stream, and what was flown."""
    out = {"mavlink": str(address), "rate": stats.rate,
           "sent": {"optical_flow_rad": stats.flow_sent, "distance_sensor": stats.distance_sent, "heartbeat": stats.heartbeats},
           "wall_s": stats.wall_s, "span_s": stats.span_s, "flow_messages_per_s": stats.messages_per_s,
           "peer_seen": stats.peer_seen, "csv": args.csv, **flight}
    if stats.rate == "realtime" and stats.lateness_s.size:  # what summary() prints: send time - due time
        ms = 1e3 * stats.lateness_s
        out["lateness_ms"] = {"mean": float(np.mean(ms)), "p99": float(np.percentile(ms, 99)), "max": float(np.max(ms))}
    return out


def _odometry_and_stream(
    args: argparse.Namespace, log: FlightLog, estimator: FlowEstimator, config: PipelineConfig, conn, address: Address
) -> tuple[StreamStats, dict]:
    """Run the odometry, stream its flow; the stream's statistics and what was flown (for ``--json``)."""
    result = run_odometry(log, estimator, config)
    origin = float(log.cam_t[0])  # time_usec counts from the first frame ("since the sensor booted")
    flow = optical_flow_rad_fields(result, log, config, sensor_id=args.sensor_id, time_origin_s=origin)
    distance = distance_sensor_fields(result, log, config.altimeter, args.sensor_id, origin) if args.distance_sensor else None
    if args.csv:
        write_text_atomic(args.csv, fields_csv(flow))
    print(f"{log.name}: {len(flow)} pairs from {estimator.name} ({result.frames_per_s:.0f} frames/s of odometry, "
          f"{int(result.failed.sum())} without estimate); sending to {address} at rate {args.rate}", flush=True)
    rot = px4_flow_rotation(log.B_T_C)
    if rot is not None:
        print(f"sensor frame = camera frame, yawed {sensor_yaw_in_body_frd(log.B_T_C):.0f} deg from body FRD: "
              f"for PX4 set SENS_FLOW_ROT={rot}")
    else:
        print("the camera frame is not a 45-deg yaw of body FRD (or does not look down): PX4's SENS_FLOW_ROT cannot express it")
    flight = {"log": log.name, "estimator": estimator.name, "pairs": len(flow), "pairs_without_estimate": int(result.failed.sum()),
              "odometry_frames_per_s": result.frames_per_s, "sens_flow_rot": rot}
    return stream(conn, flow, args.rate, distance, address=address), flight
