"""``prgflow fly``: simulate (or read) a flight, run the odometry, print the paper's Table "TrajEval".

Thin layer: arguments -> :class:`~prgflow.odometry.fly.FlyConfig` ->
:func:`~prgflow.odometry.fly.fly` (the flights, the odometry, its errors); here
only the table, TUM files (``evo_ape tum gt.txt est.txt`` reads them) and a plot
as each run finishes and, with ``--json``, machine-readable rows.
``--fusion eskf`` replaces the paper's dead-reckoning by the IMU/flow/altimeter Kalman filter
(:mod:`prgflow.odometry.fusion`); its rows and files carry ``+eskf`` after the
estimator's name, so ``--fusion none eskf`` gives both side by side.
``--on-bad-imu/range/frame`` choose what a damaged ``--log`` gets (refused by
default; see ``prgflow odometry --help`` and docs/odometry.md); the JSON rows
count what was repaired (``sensor_issues``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os

import numpy as np

from prgflow import optional
from prgflow.cli.odometry import add_policy_arguments, issues_line, load_fusion_config, policy_from_args
from prgflow.cli.options import add_json_option, nonneg_int, positive_int, write_json_result
from prgflow.io_utils import ensure_writable_dir, write_text_atomic
from prgflow.odometry.flights import PAPER_TRAJEVAL, FlightRun
from prgflow.odometry.flow_estimators import DEFAULT_ESTIMATOR
from prgflow.odometry.fly import TRAJECTORIES, FlyConfig, check_config, fly, resolve_estimators
from prgflow.odometry.fusion import FUSIONS
from prgflow.odometry.pipeline import Z_SOURCES
from prgflow.trajectory.align import ALIGNERS
from prgflow.trajectory.tum import Trajectory, write_tum


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "fly", help="simulate a flight, run the odometry, print trajectory errors (the paper's Table TrajEval)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--trajectory", default="circle", choices=TRAJECTORIES, help="simulated shape (default circle)")
    p.add_argument("--all", action="store_true", help="fly all five trajectories; the table gets the paper's numbers beside ours")
    p.add_argument("--log", metavar="PATH", help="read a EuRoC/ASL flight folder instead of simulating")
    p.add_argument("--estimator", nargs="+", default=[DEFAULT_ESTIMATOR], metavar="NAME",
                   help="flow estimator(s): a pretrained network, a classical baseline (fft, surf, ...), px4flow, oracle; "
                        "several names give one side-by-side table")
    p.add_argument("--every", type=int, default=4, help="frames between estimates (default 4, as the paper)")
    p.add_argument("--alignment", default="posyaw", choices=ALIGNERS.names(), help="trajectory alignment (default posyaw)")
    p.add_argument("--camera-noise", action="store_true", help="simulate camera noise (blur, noise, exposure)")
    p.add_argument("--both-noise", action="store_true", help="run each flight without and with camera noise")
    p.add_argument("--threads", type=positive_int, default=1,
                   help="threads of the network (ONNX Runtime session, or PyTorch process-wide; default 1)")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--duration", type=float, default=None, help="cut simulated flights to this many seconds")
    p.add_argument("--z-source", default="auto", choices=Z_SOURCES, help="vertical position from the zoom or the altimeter")
    p.add_argument("--refine-passes", type=int, default=2, help="attitude passes with the flow's acceleration removed (0 = plain Madgwick)")
    p.add_argument("--downscale", type=int, default=2, help="network patch = centre (128 * downscale) px of the frame, downscaled")
    p.add_argument("--fusion", nargs="+", default=["none"], choices=FUSIONS, metavar="{" + ",".join(FUSIONS) + "}",
                   help="none: dead-reckoning of the flow (paper, default); eskf: Kalman filter of IMU, flow and altimeter "
                        "(docs/fusion.md); several give rows side by side")
    p.add_argument("--fusion-config", default=None, metavar="JSON",
                   help="noise model of the eskf: a JSON object of FusionConfig fields (default: the simulated sensors')")
    add_policy_arguments(p)
    p.add_argument("--out", default=os.path.join("prgflow-out", "fly"), help="folder for TUM files and plots")
    add_json_option(p, "the configuration and the rows")
    p.add_argument("--no-plot", action="store_true")
    p.set_defaults(func=run)


def _save(run: FlightRun, out: str, plot: bool) -> None:
    tag = f"{run.trajectory}-{run.estimator.replace('/', '_')}{'-noise' if run.camera_noise else ''}"
    res = run.result
    ok = np.isfinite(run.gt_at_est).all(axis=1)
    write_tum(os.path.join(out, f"{tag}-est.txt"), Trajectory(res.t, res.pos, res.quat))
    gt_q = np.tile([1.0, 0, 0, 0], (int(ok.sum()), 1))  # positions are what is evaluated here
    write_tum(os.path.join(out, f"{tag}-gt.txt"), Trajectory(res.t[ok], run.gt_at_est[ok], gt_q))
    if plot:
        from prgflow.trajectory.plot import plot_trajectory

        e = run.errors
        title = f"{tag}: RMSE {e.rmse_m:.3f} m of {e.length_m:.2f} m ({e.alignment})"
        plot_trajectory(os.path.join(out, f"{tag}.png"), res.t[ok], run.alignment.apply(res.pos[ok]), run.gt_at_est[ok], title)


def format_table(rows: list[dict], with_paper: bool) -> str:
    head = f"{'Trajectory':<10} {'Estimator':<32} {'noise':<5} {'X':>6} {'Y':>6} {'Z':>6} {'RMSE':>6} {'%len':>5} {'Length':>7} {'fps':>7}"
    if with_paper:
        head += f" | {'paper X':>7} {'Y':>5} {'Z':>5} {'RMSE':>5} {'Length':>6}"
    lines = [head, "-" * len(head)]
    for r in rows:
        line = (f"{r['trajectory']:<10} {r['estimator'][:32]:<32} {'yes' if r['camera_noise'] else 'no':<5} "
                f"{r['err_x_m']:6.3f} {r['err_y_m']:6.3f} {r['err_z_m']:6.3f} {r['rmse_m']:6.3f} "
                f"{r['rmse_pct_of_length']:5.2f} {r['length_m']:7.2f} {r['frames_per_s']:7.0f}")
        if with_paper and r["trajectory"] in PAPER_TRAJEVAL:
            px, py, pz, pr, pl = PAPER_TRAJEVAL[r["trajectory"]]
            line += f" | {px:7.2f} {py:5.2f} {pz:5.2f} {pr:5.2f} {pl:6.2f}"
        lines.append(line)
    lines.append("Errors in metres after alignment: X/Y/Z mean absolute, RMSE of the 3-D error; fps = input frames/s of the "
                 "pipeline (frame rendering excluded); +eskf = fused with the IMU (docs/fusion.md)." + (" Paper columns: the paper's real flights (Table TrajEval)." if with_paper else ""))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    # output paths and options first: a bad one must not cost the run (--json: checked by prgflow.cli.main)
    ensure_writable_dir(args.out, "--out")
    config = _config(args)
    estimators = resolve_estimators(config.estimators, config.threads)  # before any flight is simulated, to fail fast
    os.makedirs(args.out, exist_ok=True)
    plot = not args.no_plot and optional.available("matplotlib")
    if not args.no_plot and not plot:  # the plot is a by-product: fly still runs, and says what brings it
        print(f"no trajectory plots: {optional.missing_message('matplotlib', 'plotting')} (or pass --no-plot)")

    def show_and_save(run_: FlightRun, row: dict) -> None:  # as each flight finishes
        _save(run_, args.out, plot=plot)
        print(format_table([row], with_paper=False).splitlines()[-2], flush=True)

    rows = fly(config, on_run=show_and_save, estimators=estimators).rows
    table = format_table(rows, with_paper=args.all or any(r["trajectory"] in PAPER_TRAJEVAL for r in rows))
    print()
    print(table)
    write_text_atomic(os.path.join(args.out, "table.txt"), table + "\n")
    write_json_result(args.json, {"config": _config_record(config), "rows": rows})
    for r in rows:
        if r["sensor_issues"]:
            print(f"{r['trajectory']} {r['estimator']}: damaged log repaired as asked: {issues_line(r['sensor_issues'])}")
    print(f"TUM files{' and plots' if plot else ''} in {args.out} (check with: evo_ape tum <traj>-gt.txt <traj>-est.txt)")
    return 0


def _config(args: argparse.Namespace) -> FlyConfig:
    """The library's configuration of ``args``; its checks run before the ``--fusion-config`` file is read."""
    config = FlyConfig(trajectories=TRAJECTORIES if args.all else (args.trajectory,), log=args.log,
                       estimators=tuple(args.estimator), every=args.every, alignment=args.alignment,
                       camera_noise=(False, True) if args.both_noise else (args.camera_noise,), threads=args.threads,
                       seed=args.seed, duration=args.duration, z_source=args.z_source,
                       refine_passes=args.refine_passes, downscale=args.downscale, fusions=tuple(args.fusion),
                       policy=policy_from_args(args))
    check_config(config)
    return dataclasses.replace(config, fusion_config=load_fusion_config(args.fusion_config))


def _config_record(config: FlyConfig) -> dict:
    """The ``config`` object of ``--json``."""
    return {"every": config.every, "alignment": config.alignment, "seed": config.seed, "z_source": config.z_source,
            "refine_passes": config.refine_passes, "downscale": config.downscale, "fusion": list(config.fusions),
            "fusion_config": dataclasses.asdict(config.fusion_config), "policy": dataclasses.asdict(config.policy)}
