"""Graders for chapter 9's exercises, on the engine of :mod:`acbook.exercises`. See chapter 9,
"Exercises".

Each checker runs the reader's function on cases the reader does not see, compares every answer
with acbook's own (:mod:`acbook.trust_region`, which the chapter checks against PPO's loss and
against exact sums) and prints one line: right on every case, or the first case that fails, with
its inputs and, where the answer is what a common mistake gives, which mistake. It returns a
:class:`~acbook.exercises.Verdict`; ``Verdict.require()`` raises for CI.
"""

from __future__ import annotations

import math

import torch

from acbook.exercises import Case, Mistake, Verdict, _grade, _Task
from acbook.trust_region import clip_g, gaussian_clip_fraction

__all__ = ["check_clip_objective", "check_visitation", "check_clip_fraction"]

_F = torch.float64


def _t(*x) -> torch.Tensor:
    return torch.tensor(x, dtype=_F)


# ---------------------------------------------------------------- the clip objective


def _clip(ratio, adv, clip_eps):
    return torch.minimum(ratio * adv, clip_g(adv, clip_eps))


def check_clip_objective(fn, quiet: bool = False) -> Verdict:
    """``fn(ratio, adv, clip_eps) -> tensor shaped like ratio``: min(w Â, clip(w, 1 − ε, 1 + ε) Â)
    per sample, not averaged and not negated."""
    gen = torch.Generator().manual_seed(909)
    wide_w = (torch.exp(0.5 * torch.randn(3, 4, generator=gen, dtype=_F)) * 100).round() / 100
    wide_a = (torch.randn(3, 4, generator=gen, dtype=_F) * 100).round() / 100
    data = [
        ("ratio inside [1 − ε, 1 + ε], Â > 0", _t(1.1), _t(2.0), 0.2),
        ("ratio above 1 + ε, Â > 0: the clipped term is the smaller", _t(1.5), _t(2.0), 0.2),
        ("ratio above 1 + ε, Â < 0: the unclipped term is the smaller", _t(1.5), _t(-2.0), 0.2),
        ("ratio below 1 − ε, Â > 0: the unclipped term is the smaller", _t(0.5), _t(2.0), 0.2),
        ("ratio below 1 − ε, Â < 0: the clipped term is the smaller", _t(0.5), _t(-2.0), 0.2),
        ("Â = 0", _t(1.7), _t(0.0), 0.2),
        ("a ratio exactly on the edge 1 + ε", _t(1.2), _t(3.0), 0.2),
        ("ε = 0.1", _t(1.15, 0.85), _t(1.0, -1.0), 0.1),
        ("a batch [7] with every case at once", _t(0.5, 0.5, 0.95, 1.05, 1.5, 1.5, 1.0),
         _t(2.0, -2.0, 1.0, -1.0, 2.0, -2.0, 0.0), 0.2),
        ("a batch [T, N] = [3, 4]", wide_w, wide_a, 0.3),
    ]
    cases = [Case(name, (w, a, eps), _clip(w, a, eps), ("t", "env")) for name, w, a, eps in data]
    mistakes = [  # in this order, each is the first to match where it first goes wrong
        Mistake("only the clipped term is kept (the minimum with w Â is missing)",
                lambda w, a, e: w.clamp(1 - e, 1 + e) * a),
        Mistake("ε is fixed at 0.2 whatever is passed", lambda w, a, e: _clip(w, a, 0.2)),
        Mistake("the result is negated (that is the loss, not the objective)", lambda w, a, e: -_clip(w, a, e)),
        Mistake("the advantage is clipped instead of the ratio",
                lambda w, a, e: torch.minimum(w * a, w * a.clamp(1 - e, 1 + e))),
        Mistake("g(ε, Â) has its two branches swapped ((1 − ε) Â for Â ≥ 0)",
                lambda w, a, e: torch.minimum(w * a, torch.where(a >= 0, (1 - e) * a, (1 + e) * a))),
        Mistake("the maximum is taken instead of the minimum",
                lambda w, a, e: torch.maximum(w * a, w.clamp(1 - e, 1 + e) * a)),
    ]
    task = _Task(("ratio", "adv", "clip_eps"), cases, mistakes,
                 "both signs of Â on both sides of the range, Â = 0, the edge, another ε, [T] and [T, N]",
                 "a tensor shaped like ratio: min(ratio · adv, clip(ratio, 1 − ε, 1 + ε) · adv) per sample",
                 rtol=1e-9, atol=1e-12)
    return _grade(fn, task, quiet=quiet)


# ---------------------------------------------------------------- the discounted visitation


def _visitation(P_pi, rho0, gamma):
    eye = torch.eye(P_pi.shape[0], dtype=_F)
    return (1 - gamma) * torch.linalg.solve((eye - gamma * P_pi).T, rho0)


def check_visitation(fn, quiet: bool = False) -> Verdict:
    """``fn(P_pi [S, S], rho0 [S], gamma) -> [S]``: d(s) = (1 − γ) Σ_t γ^t Pr(s_t = s), where
    ``P_pi[s, s']`` is the probability of moving from s to s' and 0 ≤ γ < 1."""
    gen = torch.Generator().manual_seed(919)
    P = torch.softmax(2 * torch.randn(4, 4, generator=gen, dtype=_F), -1)
    rho = torch.softmax(torch.randn(4, generator=gen, dtype=_F), -1)
    cycle = torch.roll(torch.eye(3, dtype=_F), 1, dims=1)  # s → s + 1 (mod 3)
    data = [
        ("a 3-state cycle s → s + 1 from state 0, γ = 0.5", cycle, _t(1.0, 0.0, 0.0), 0.5),
        ("a random 4-state P_π (not symmetric), γ = 0.9", P, rho, 0.9),
        ("γ = 0: d is the start distribution", P, rho, 0.0),
        ("γ = 0.99", P, rho, 0.99),
        ("s0 → s1, which absorbs; start in s0, γ = 0.8", _t([0.0, 1.0], [0.0, 1.0]), _t(1.0, 0.0), 0.8),
        ("one state", _t([1.0]), _t(1.0), 0.7),
    ]
    cases = [Case(name, (P_, r, g), _visitation(P_, r, g), ("s",)) for name, P_, r, g in data]
    eye = lambda P_: torch.eye(P_.shape[0], dtype=_F)  # noqa: E731
    mistakes = [
        Mistake("P_π enters untransposed (the mass flows backwards, from s' to s)",
                lambda P_, r, g: (1 - g) * torch.linalg.solve(eye(P_) - g * P_, r)),
        Mistake("the factor (1 − γ) is missing (d does not sum to 1)",
                lambda P_, r, g: torch.linalg.solve(eye(P_) - g * P_.T, r)),
        Mistake("the sum starts at t = 1 instead of t = 0 (one step too late)",
                lambda P_, r, g: (1 - g) * torch.linalg.solve(eye(P_) - g * P_.T, P_.T @ r)),
        Mistake("the weights are γ^(t+1) instead of γ^t",
                lambda P_, r, g: g * _visitation(P_, r, g)),
    ]
    task = _Task(("P_pi", "rho0", "gamma"), cases, mistakes,
                 "a cycle, a random non-symmetric P_π, γ = 0 and 0.99, an absorbing state, one state",
                 "a tensor of shape [S] that sums to 1", rtol=1e-9, atol=1e-12)
    return _grade(fn, task, quiet=quiet)


# ---------------------------------------------------------------- the clip fraction from the KL


def _phi(x: float) -> float:
    return 0.5 * math.erfc(-x / math.sqrt(2))


def _tails(kl, eps, mean, sd, lower=True):
    up = 1 - _phi((math.log1p(eps) - mean) / sd)
    return up + (_phi((math.log1p(-eps) - mean) / sd) if lower else 0.0)


def check_clip_fraction(fn, quiet: bool = False) -> Verdict:
    """``fn(kl, clip_eps) -> float``: P(|w − 1| > ε) under the old policy, when the new Gaussian
    policy is the old one with its mean moved (log w ~ N(−kl, 2 kl)); 0 at kl = 0."""
    data = [(0.01, 0.2), (0.001, 0.2), (0.05, 0.2), (0.02, 0.1), (0.5, 0.3), (0.0, 0.2)]
    cases = [Case(f"KL = {kl:g}, ε = {eps:g}" + (" (the same policy)" if kl == 0 else ""),
                  (kl, eps), gaussian_clip_fraction(kl, eps), ()) for kl, eps in data]
    sd2 = lambda kl: math.sqrt(2 * kl)  # noqa: E731
    mistakes = [
        Mistake("only the upper tail w > 1 + ε is counted", lambda kl, e: _tails(kl, e, -kl, sd2(kl), lower=False)),
        Mistake("the variance of log w is taken as KL instead of 2 KL",
                lambda kl, e: _tails(kl, e, -kl, math.sqrt(kl))),
        Mistake("the mean of log w is taken as 0 instead of −KL", lambda kl, e: _tails(kl, e, 0.0, sd2(kl))),
        Mistake("the mean of log w is taken as +KL instead of −KL", lambda kl, e: _tails(kl, e, kl, sd2(kl))),
        Mistake("the range is ±ε on the log scale instead of log(1 ± ε)",
                lambda kl, e: 1 - _phi((e + kl) / sd2(kl)) + _phi((-e + kl) / sd2(kl))),
    ]
    task = _Task(("kl", "clip_eps"), cases, mistakes, "small and large KL, ε = 0.1, 0.2, 0.3, KL = 0",
                 "a float: the share of samples with |w − 1| > ε", rtol=0.0, atol=1e-6)
    return _grade(fn, task, quiet=quiet)
