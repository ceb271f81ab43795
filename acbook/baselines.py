"""Baselines for the policy gradient, computed exactly in one state. See chapter 2.

One state s, a finite action set, and the one-sample estimator of the policy gradient

    ĝ = ∇_θ log π_θ(a|s) · (Q(s, a) - b),    a ~ π_θ(·|s).

Shapes: ``probs`` [A] is π(·|s); ``scores`` [A, P] has row a = ∇_θ log π_θ(a|s) for P
parameters; ``q`` [A] is Q(s, ·). A baseline ``b`` is a number, or one number per parameter
component ([P]). Moments are exact sums over the actions, no sampling. float64 throughout.
"""

from __future__ import annotations

import torch

from acbook.tabular import _tensor as _f64  # float64, finite, with a named error

__all__ = ["estimator_moments", "estimator_variance", "optimal_baseline", "score_matrix", "softmax_scores"]

_ATOL = 1e-9


def _inputs(probs, scores, q):
    probs, scores, q = _f64(probs, "probs"), _f64(scores, "scores"), _f64(q, "q")
    if probs.dim() != 1:
        raise ValueError(f"probs must have shape [A] (π(·|s) of one state), got {list(probs.shape)}")
    A = probs.shape[0]
    if (probs < 0).any() or abs(probs.sum().item() - 1.0) > _ATOL:
        raise ValueError(f"probs must be a distribution over the {A} actions (>= 0, sum 1), got {probs.tolist()}")
    if scores.dim() != 2 or scores.shape[0] != A:
        raise ValueError(f"scores must have shape [A, P] = [{A}, P] (row a = ∇ log π(a|s)), got {list(scores.shape)}")
    if q.shape != (A,):
        raise ValueError(f"q must have shape [A] = [{A}] (Q(s, a) per action), got {list(q.shape)}")
    return probs, scores, q


def score_matrix(log_probs, theta) -> torch.Tensor:
    """[A, P]: row a is ∇_θ log π_θ(a), by autograd; ``log_probs(theta)`` returns the [A] log-probabilities."""
    theta = _f64(theta, "theta")
    if theta.dim() != 1:
        raise ValueError(f"theta must be a vector of parameters [P], got shape {list(theta.shape)}")
    return torch.autograd.functional.jacobian(log_probs, theta)


def softmax_scores(logits) -> tuple[torch.Tensor, torch.Tensor]:
    """(probs [A], scores [A, A]) of π = softmax(logits), the scores by autograd. See chapter 2."""
    logits = _f64(logits, "logits")
    return torch.softmax(logits, -1), score_matrix(lambda z: torch.log_softmax(z, -1), logits)


def estimator_moments(probs, scores, q, b=0.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Exact (mean [P], variance [P]) per component of ĝ = scores[a] (q[a] - b), a ~ probs.

    The mean is E[∇ log π · Q] whatever ``b`` is; that is the unbiasedness of a baseline.
    """
    probs, scores, q = _inputs(probs, scores, q)
    b = _f64(b, "b")
    if b.shape not in ((), (scores.shape[1],)):
        raise ValueError(f"b must be a number or have shape [P] = [{scores.shape[1]}], got {list(b.shape)}")
    g_hat = scores * (q[:, None] - b)  # [A, P]: the estimate each action would give
    mean = probs @ g_hat
    return mean, probs @ g_hat.pow(2) - mean.pow(2)


def estimator_variance(probs, scores, q, b=0.0) -> torch.Tensor:
    """Total variance E‖ĝ - Eĝ‖² (the trace of ĝ's covariance), a number."""
    return estimator_moments(probs, scores, q, b)[1].sum()


def optimal_baseline(probs, scores, q, per_component: bool = False) -> torch.Tensor:
    """The b that minimizes the variance: b* = E[‖g‖² Q] / E[‖g‖²], with g = ∇ log π(a|s).

    That b minimizes the total variance. ``per_component=True`` minimizes each component's
    variance separately: b*_k = E[g_k² Q] / E[g_k²], shape [P]. See chapter 2.
    """
    probs, scores, q = _inputs(probs, scores, q)
    w = scores.pow(2) if per_component else scores.pow(2).sum(-1, keepdim=True)  # [A, P] or [A, 1]
    den = probs @ w
    if (den <= 0).any():
        raise ValueError("E[g²] = 0: the score is zero for every action with probability > 0, so no baseline changes the variance")
    b = (probs @ (w * q[:, None])) / den
    return b if per_component else b[0]
