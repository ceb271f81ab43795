"""The optimizer step every learner takes: backward, global gradient-norm clip, step. See chapter 8."""

from __future__ import annotations

import math

import torch

__all__ = ["clipped_step"]


def clipped_step(opt: torch.optim.Optimizer, params, loss: torch.Tensor, max_norm, measure: bool = True) -> float:
    """One optimizer step on ``loss`` with the global gradient norm clipped to ``max_norm``
    (None or <= 0: no clipping); returns the norm before clipping. With ``measure=False`` and no
    clipping the norm is not computed (nan is returned) and nothing waits for the device.

    ``loss`` is not checked: a non-finite one shows in the update's metrics, which the learner
    checks once per update (:meth:`acbook.learners.base.LearnerBase.checked`)."""
    opt.zero_grad()
    loss.backward()
    clip = max_norm is not None and max_norm > 0
    norm = math.nan
    if clip or measure:
        norm = float(torch.nn.utils.clip_grad_norm_(list(params), float(max_norm) if clip else math.inf))
    opt.step()
    return norm
