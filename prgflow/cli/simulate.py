"""``prgflow simulate``: fly a simulated drone and write the flight as a EuRoC/ASL folder.

The output folder is checked before anything is simulated; a folder that
already holds a flight (``DIR/mav0``) is refused unless ``--overwrite``, and
the new flight replaces it only once it is completely written.
"""

from __future__ import annotations

import argparse
import os

from tqdm import tqdm

from prgflow.cli.options import add_json_option, nonneg_int, write_json_result
from prgflow.errors import InputError
from prgflow.io_utils import ensure_writable_dir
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
    p.add_argument("--overwrite", action="store_true", help="replace a flight already in DIR/mav0 (refused otherwise)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of attitude excitation and sensor noise (default 0)")
    p.add_argument("--camera-noise", action="store_true", help="add read/shot noise, defocus, motion blur, exposure changes")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="cut the flight after S seconds")
    add_json_option(p, "the flight: folder, duration, sample counts, flown length, files")
    p.set_defaults(func=run)


def check_out(out: str, overwrite: bool) -> None:
    """InputError now if ``out`` cannot take the flight (not writable, or it holds one and no ``--overwrite``)."""
    ensure_writable_dir(out, "--out")
    mav = os.path.join(out, "mav0")
    if os.path.lexists(mav) and not overwrite:
        raise InputError(f"--out {out}: {mav} already holds a flight; choose another folder, or pass --overwrite to replace it")


def run(args: argparse.Namespace) -> int:
    check_out(args.out, args.overwrite)
    log = simulate_flight(args.trajectory, seed=args.seed, camera_noise=args.camera_noise, duration=args.duration)
    with tqdm(total=len(log), unit="frame", desc=f"writing {log.name}") as bar:
        mav = write_euroc(log, args.out, progress=lambda done, _total: bar.update(done - bar.n), overwrite=args.overwrite)
    print(
        f"{log.name}: {log.cam_t[-1]:.2f} s, {len(log)} frames, {len(log.imu_t)} IMU, {len(log.range_t)} sonar, "
        f"{len(log.gt_t)} ground-truth samples; path {log.meta['length_m']:.2f} m flown -> {mav}"
    )
    frames = os.path.join(mav, "cam0", "data")
    write_json_result(args.json, {
        "name": log.name, "trajectory": args.trajectory, "seed": args.seed, "camera_noise": args.camera_noise,
        "out": args.out, "mav0": mav, "duration_s": float(log.cam_t[-1]), "frames": len(log),
        "imu_samples": len(log.imu_t), "range_samples": len(log.range_t), "ground_truth_samples": len(log.gt_t),
        "length_m": float(log.meta["length_m"]), "frames_dir": frames, "files": _files_but_frames(mav, frames),
    })
    return 0


def _files_but_frames(mav: str, frames: str) -> list[str]:
    """Every file written under ``mav`` but the frame images (``frames``), sorted."""
    return sorted(os.path.join(root, n) for root, _dirs, names in os.walk(mav) if root != frames for n in names)
