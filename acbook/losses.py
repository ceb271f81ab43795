"""Actor and critic losses of the on-policy actor-critic, as pure functions. See chapter 8.

Every function takes an optional boolean ``mask`` of the batch shape: only entries where it is
True count (the NEXT_STEP autoreset transitions from :func:`acbook.returns.autoreset_mask` are
False). ``reduction="mean"`` averages over the counted entries, ``"sum"`` adds them; the
lecture's walkthrough writes the critic loss as a plain sum of squares (no ½), and the mean
differs from it only by the batch size, which the learning rate absorbs.
"""

from __future__ import annotations

import torch

__all__ = ["masked_mean", "policy_gradient_loss", "value_loss", "explained_variance"]


def _check(name: str, x: torch.Tensor, like: torch.Tensor, like_name: str) -> None:
    if x.shape != like.shape:
        raise ValueError(f"{name} must have the shape of {like_name} {list(like.shape)}, got {list(x.shape)}")


def _reduce(x: torch.Tensor, mask: torch.Tensor | None, reduction: str, what: str) -> torch.Tensor:
    if reduction not in ("mean", "sum"):
        raise ValueError(f"{what}: reduction must be 'mean' or 'sum', got {reduction!r}")
    if mask is None:
        return x.mean() if reduction == "mean" else x.sum()
    _check("mask", mask, x, what + " terms")
    m = mask.to(x.dtype)
    total = (x * m).sum()
    return total / m.sum().clamp_min(1.0) if reduction == "mean" else total


def masked_mean(x: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """Mean of ``x`` over the entries where ``mask`` is True (all entries if None)."""
    return _reduce(x, mask, "mean", "masked_mean")


def policy_gradient_loss(log_prob, advantages, mask=None, reduction="mean") -> torch.Tensor:
    """L(θ) = −Σ log π_θ(a|s) · Â (mean or sum over valid steps); −∇L is chapter 8's ∇_θ J.

    ``advantages`` are constants (detached): the critic gets no gradient from here.
    """
    _check("advantages", advantages, log_prob, "log_prob")
    return _reduce(-log_prob * advantages.detach(), mask, reduction, "policy_gradient_loss")


def value_loss(values, targets, mask=None, reduction="mean") -> torch.Tensor:
    """L(φ) = Σ (V̂_φ(s) − y)², squared error without ½ (mean or sum); targets are constants."""
    _check("targets", targets, values, "values")
    return _reduce((values - targets.detach()).pow(2), mask, reduction, "value_loss")


def explained_variance(values: torch.Tensor, targets: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """1 − Var[y − V̂] / Var[y] over valid steps: 1 is a perfect critic, 0 no better than a constant.

    NaN when the targets have zero variance.
    """
    _check("targets", targets, values, "values")
    if mask is not None:
        _check("mask", mask, values, "values")
        values, targets = values[mask], targets[mask]
    var_y = targets.var(unbiased=False)
    ev = 1.0 - (targets - values).var(unbiased=False) / var_y
    return torch.where(var_y > 0, ev, torch.full_like(ev, float("nan")))
