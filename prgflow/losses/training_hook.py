"""The hook :func:`prgflow.training.train` calls for a loss other than "supervised".

``TrainConfig.loss`` is either

* a photometric shorthand (``"SSIM(I) + 0.1*L1(C(I))"``): self-supervised
  training, :class:`~prgflow.losses.selfsupervised.SelfSupervisedLoss` on the
  final block's prediction, with ``TrainConfig.extra["self_supervised"] =
  {"blur_sigmas": [...], "range_weight": w, "symmetric": bool}`` switching on its regularisers
  (the range bound is the training gamma); or
* ``"distill"``: model distillation ``L_TS`` from a trained teacher described by
  ``TrainConfig.extra["teacher"] = {"arch", "size", "warps", "grey", "weights"}``.

The returned callable has the loop's signature ``(preds, target, x, model) -> loss``
with ``x`` the network input ``[B, 2C, 128, 128]`` in [0, 1].

A loss with parameters of its own (``Robust``'s learnable alpha) is not in the
loop's optimiser, which only knows the model; the callable keeps its own Adam
(same learning rate) and applies it at the start of the next call, to the
gradients the loop's ``backward()`` left on the loss's parameters (one step of
lag).  Those parameters are not in the model's checkpoints: a resumed run
restarts them from their initial value.
"""

from __future__ import annotations

from typing import Callable

import torch

from prgflow.errors import ConfigError
from prgflow.losses.compression import distillation_loss
from prgflow.losses.selfsupervised import SelfSupervisedLoss
from prgflow.losses.shorthand import parse_loss

LossFn = Callable[[list, torch.Tensor, torch.Tensor, torch.nn.Module], torch.Tensor]


def _self_supervised(spec: str, lr: float, options: dict, gamma: tuple[float, float, float]) -> LossFn:
    known = {"blur_sigmas", "range_weight", "symmetric"}
    if set(options) - known:
        raise ConfigError(f"unknown self_supervised option(s) {sorted(set(options) - known)}; known: {sorted(known)}")
    loss = SelfSupervisedLoss(
        parse_loss(spec), blur_sigmas=tuple(options.get("blur_sigmas", (0.0,))),
        range_bound=gamma, range_weight=float(options.get("range_weight", 0.0)),
        symmetric=bool(options.get("symmetric", False)),
    )
    params = [p for p in loss.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=lr) if params else None

    def loss_fn(preds, _target, x, _model):
        if opt is not None:
            if params[0].grad is not None:
                opt.step()
            opt.zero_grad(set_to_none=True)
            loss.to(x.device)
        return loss(x, preds)

    loss_fn.module = loss  # type: ignore[attr-defined]  # for inspection (e.g. the learnt alpha)
    return loss_fn


def _teacher(extra: dict) -> torch.nn.Module:
    from prgflow.models import create_model
    from prgflow.models.weights import load_weights

    info = extra.get("teacher")
    keys = ("arch", "size", "warps", "grey", "weights")
    if not isinstance(info, dict) or any(k not in info for k in keys):
        raise ConfigError(f'loss "distill" needs extra.teacher = {{{", ".join(keys)}}} describing a trained teacher')
    teacher = create_model(info["arch"], info["size"], info["warps"], 1 if info["grey"] else 3)
    load_weights(teacher, info["weights"])
    teacher.eval()
    for p in teacher.parameters():
        p.requires_grad_(False)
    return teacher


def build_training_loss(cfg) -> LossFn:
    """``cfg``: a :class:`prgflow.training.TrainConfig` (duck-typed: ``loss``, ``lr``, ``extra``)."""
    if cfg.loss == "distill":
        teacher = _teacher(cfg.extra)

        def distill_fn(preds, _target, x, _model):
            with torch.no_grad():
                h_t = teacher.to(x.device)(x)[-1]
            return distillation_loss(h_t, preds[-1])

        return distill_fn
    return _self_supervised(cfg.loss, cfg.lr, dict(cfg.extra.get("self_supervised", {})), cfg.gamma_values)
