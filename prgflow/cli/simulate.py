"""``prgflow simulate``: fly a simulated drone and write the flight as a EuRoC/ASL folder."""

from __future__ import annotations

import argparse

from tqdm import tqdm

from prgflow.simulation import TRAJECTORIES, simulate_flight, write_euroc


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="simulate a flight (camera, IMU, sonar, ground truth) and write it in the EuRoC layout",
        description="Simulate one of the paper's trajectories over a textured ground plane and write "
        "DIR/mav0/{cam0,imu0,mag0,range0,state_groundtruth_estimate0}.",
    )
    p.add_argument("--trajectory", default="circle", choices=TRAJECTORIES.names(), help="flight shape (default circle)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (DIR/mav0/... is written)")
    p.add_argument("--seed", type=int, default=0, help="seed of attitude excitation and sensor noise (default 0)")
    p.add_argument("--camera-noise", action="store_true", help="add read/shot noise, defocus, motion blur, exposure changes")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="cut the flight after S seconds")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    log = simulate_flight(args.trajectory, seed=args.seed, camera_noise=args.camera_noise, duration=args.duration)
    with tqdm(total=len(log), unit="frame", desc=f"writing {log.name}") as bar:
        mav = write_euroc(log, args.out, progress=lambda done, _total: bar.update(done - bar.n))
    print(
        f"{log.name}: {log.cam_t[-1]:.2f} s, {len(log)} frames, {len(log.imu_t)} IMU, {len(log.range_t)} sonar, "
        f"{len(log.gt_t)} ground-truth samples; path {log.meta['length_m']:.2f} m -> {mav}"
    )
    return 0
