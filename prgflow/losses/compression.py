"""Compression losses (paper Sec. "Discussion", Eq. projloss and TSloss).

    L_Proj = l1 L_s(h_true, h_T) + l2 L_s(h_true, h_S) + l3 L_s(h_T, h_S)     (Eq. projloss)
    L_TS   = L_s(h_T, h_S)                                                     (Eq. TSloss)

``L_s`` is :func:`prgflow.losses.supervised.l2_norm_loss`; the paper uses
``(l1, l2, l3) = (1.0, 1.0, 0.1)``.  For ``L_Proj`` teacher and student are
trained together (ProjectionNet, Ravi 2017); the teacher's prediction is
detached in the third term by default so that the small student does not pull
the teacher towards itself (ProjectionNet trains the projection net from the
trainer's outputs; ``detach_teacher=False`` trains both through it).  ``L_TS``
learns from an already trained, frozen teacher (Hinton et al. 2015), so the
teacher is always detached there.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from prgflow.losses.supervised import l2_norm_loss


@dataclass(frozen=True)
class ProjectionWeights:
    truth_teacher: float = 1.0  # lambda_1
    truth_student: float = 1.0  # lambda_2
    teacher_student: float = 0.1  # lambda_3


def projection_loss(
    h_true: torch.Tensor,
    h_teacher: torch.Tensor,
    h_student: torch.Tensor,
    weights: ProjectionWeights = ProjectionWeights(),
    detach_teacher: bool = True,
) -> torch.Tensor:
    """L_Proj (Eq. projloss) on final predictions ``[B, 3]``."""
    t_for_student = h_teacher.detach() if detach_teacher else h_teacher
    return (
        weights.truth_teacher * l2_norm_loss(h_teacher, h_true)
        + weights.truth_student * l2_norm_loss(h_student, h_true)
        + weights.teacher_student * l2_norm_loss(h_student, t_for_student)
    )


def distillation_loss(h_teacher: torch.Tensor, h_student: torch.Tensor) -> torch.Tensor:
    """L_TS (Eq. TSloss): the student regresses the frozen teacher's predictions."""
    return l2_norm_loss(h_student, h_teacher.detach())
