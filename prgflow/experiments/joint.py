"""Teacher and student trained together with the projection loss L_Proj (paper Eq. projloss).

:func:`prgflow.training.train` trains one network; ProjectionNet-style
compression trains two at once, so this small loop does it with the same data
stream (:class:`prgflow.data.stream.StepBatches`: batch ``k`` is a pure
function of ``(seed, k)``) and the same Adam settings.  It writes the
student's weights and a ``last.json`` in the layout of
:mod:`prgflow.training.checkpoint` (``{"weights": ..., "finished": ...}``), so
the runner reads its result like any other run.  It is not resumable mid-run
(a rerun starts over); budgets here are minutes.
"""

from __future__ import annotations

import logging
import os
import time

import torch

from prgflow.data.pairs import resolve_gamma
from prgflow.data.stream import StepBatches, StreamConfig
from prgflow.io_utils import write_json_atomic
from prgflow.losses.compression import ProjectionWeights, projection_loss
from prgflow.losses.transforms import network_input
from prgflow.models import create_model
from prgflow.training.checkpoint import save_weights
from prgflow.training.config import TrainConfig
from prgflow.training.schedule import SCHEDULES

log = logging.getLogger(__name__)


def train_projection(student_spec, budget, out_dir: str, weights: ProjectionWeights = ProjectionWeights()) -> dict:
    """Train ``student_spec.teacher`` and ``student_spec`` jointly for ``budget.steps`` steps."""
    t_spec = student_spec.teacher
    in_ch = 1 if student_spec.grey else 3
    torch.manual_seed(budget.seed)
    teacher = create_model(t_spec.arch, t_spec.size, t_spec.warps, in_ch)
    student = create_model(student_spec.arch, student_spec.size, student_spec.warps, in_ch)
    teacher.detach_warps = student.detach_warps = budget.detach_warps
    opt = torch.optim.Adam(list(teacher.parameters()) + list(student.parameters()), lr=budget.lr)
    factor = SCHEDULES.get(budget.schedule)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: factor(s, budget.steps, budget.warmup_steps, TrainConfig.min_lr_ratio))
    stream = StepBatches(
        StreamConfig(
            source=budget.source, gamma=resolve_gamma(student_spec.gamma), da_strength=1.0 if student_spec.da else 0.0,
            grey=student_spec.grey, batch_size=budget.batch_size, seed=budget.seed,
        )
    )
    os.makedirs(out_dir, exist_ok=True)
    t0, losses = time.time(), []
    teacher.train()
    student.train()
    for step in range(budget.steps):
        x_u8, h = stream[step]
        x = network_input(x_u8.float().div_(255.0), student_spec.input)
        loss = projection_loss(h, teacher(x)[-1], student(x)[-1], weights)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        losses.append(loss.item())
        if (step + 1) % 50 == 0:
            log.info("projection %s step %d: loss %.4f", os.path.basename(out_dir), step + 1, sum(losses[-50:]) / 50)
    save_weights(student, os.path.join(out_dir, "student.safetensors"), {"step": budget.steps})
    save_weights(teacher, os.path.join(out_dir, "teacher.safetensors"), {"step": budget.steps})
    state = {"step": budget.steps, "weights": "student.safetensors", "finished": True, "elapsed_s": time.time() - t0,
             "first_loss": losses[0] if losses else None, "last_loss": sum(losses[-20:]) / max(len(losses[-20:]), 1)}
    write_json_atomic(os.path.join(out_dir, "last.json"), state)
    return state
