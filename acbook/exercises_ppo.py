"""Checkers for chapter 9's exercises: each runs the reader's function on cases the reader does not
see, and says it is right or names the first case where it is wrong. See chapter 9, "Exercises".

A checker returns a :class:`Passed` (shown as one line) or raises :class:`WrongAnswer`, an
``AssertionError`` whose message names the case, what was expected and what came back. The
expected values come from acbook's own functions (:mod:`acbook.trust_region`), which the chapter
checks against PPO's loss and against exact sums.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from typing import Callable

import torch

from acbook.trust_region import clip_g, gaussian_clip_fraction

__all__ = ["Passed", "WrongAnswer", "check_clip_objective", "check_visitation", "check_clip_fraction"]

F64 = torch.float64


class WrongAnswer(AssertionError):
    """The reader's function gave a wrong result (or raised) on a named case."""


@dataclass(frozen=True)
class Passed:
    """Every hidden case agreed."""

    exercise: str
    cases: int

    def __repr__(self) -> str:
        return f"✓ {self.exercise}: right on all {self.cases} hidden cases"

    def _repr_html_(self) -> str:
        return f"<div class='acbook-claim acbook-claim-exact'><b>{html.escape(repr(self))}</b></div>"


def _short(x) -> str:
    if isinstance(x, torch.Tensor):
        x = x.tolist()
    if isinstance(x, float):
        return f"{x:.6g}"
    if isinstance(x, list):
        flat = x if not x or not isinstance(x[0], list) else [v for row in x for v in row]
        text = ", ".join(f"{v:.6g}" for v in flat[:6])
        return f"[{text}{', ...' if len(flat) > 6 else ''}]"
    return repr(x)


def _run(exercise: str, fn: Callable, cases, *, atol: float, rtol: float = 0.0) -> Passed:
    """Call ``fn(*args)`` on each ``(label, args, expected)``; raise on the first disagreement."""
    if not callable(fn):
        raise WrongAnswer(f"{exercise}: pass your function itself (not its result), got {fn!r}")
    for label, args, expected in cases:
        try:
            got = fn(*args)
        except Exception as err:  # the reader's code: any error is an answer to report
            raise WrongAnswer(f"{exercise}: on the case '{label}' your function raised "
                              f"{type(err).__name__}: {err}") from None
        exp = torch.as_tensor(expected, dtype=F64)
        try:
            out = torch.as_tensor(got, dtype=F64)
        except (TypeError, ValueError, RuntimeError):
            raise WrongAnswer(f"{exercise}: on the case '{label}' your function returned {got!r}, "
                              f"not a number or tensor") from None
        if out.shape != exp.shape:
            raise WrongAnswer(f"{exercise}: on the case '{label}' expected shape {list(exp.shape)}, "
                              f"got {list(out.shape)}")
        if not torch.allclose(out, exp, atol=atol, rtol=rtol):
            raise WrongAnswer(f"{exercise}: wrong on the case '{label}': expected {_short(exp)}, "
                              f"got {_short(out)}")
    return Passed(exercise, len(cases))


# ---------------------------------------------------------------- exercise: the clip objective


def _clip_reference(ratio, adv, clip_eps):
    return torch.minimum(ratio * adv, clip_g(adv, clip_eps))


def _clip_cases():
    t = lambda *x: torch.tensor(x, dtype=F64)  # noqa: E731
    g = torch.Generator().manual_seed(9)
    wide_w = torch.exp(0.5 * torch.randn(6, 4, generator=g, dtype=F64))
    wide_a = torch.randn(6, 4, generator=g, dtype=F64)
    mixed_w, mixed_a = t(0.5, 0.5, 0.95, 1.05, 1.5, 1.5, 1.0), t(2.0, -2.0, 1.0, -1.0, 2.0, -2.0, 0.0)
    cases = [
        ("ratio 1.1 inside [0.8, 1.2], Â = +2", (t(1.1), t(2.0), 0.2)),
        ("ratio 1.5 above 1 + ε, Â = +2: the clipped term is the smaller", (t(1.5), t(2.0), 0.2)),
        ("ratio 1.5 above 1 + ε, Â = −2: the unclipped term is the smaller", (t(1.5), t(-2.0), 0.2)),
        ("ratio 0.5 below 1 − ε, Â = +2: the unclipped term is the smaller", (t(0.5), t(2.0), 0.2)),
        ("ratio 0.5 below 1 − ε, Â = −2: the clipped term is the smaller", (t(0.5), t(-2.0), 0.2)),
        ("Â = 0", (t(1.7), t(0.0), 0.2)),
        ("ratio exactly 1 + ε", (t(1.2), t(3.0), 0.2)),
        ("ε = 0.1 instead of 0.2, ratio 1.15, Â = +1", (t(1.15), t(1.0), 0.1)),
        ("a batch [7] with every case at once", (mixed_w, mixed_a, 0.2)),
        ("a batch of shape [T, N] = [6, 4] (keep the shape: one value per sample)", (wide_w, wide_a, 0.3)),
    ]
    return [(label, args, _clip_reference(*args)) for label, args in cases]


def check_clip_objective(fn: Callable) -> Passed:
    """Exercise: ``fn(ratio, adv, clip_eps)`` returns PPO's objective per sample (same shape).

    The objective is min(w Â, clip(w, 1 − ε, 1 + ε) Â) elementwise, not averaged and not negated.
    """
    return _run("clip objective", fn, _clip_cases(), atol=1e-12)


# ---------------------------------------------------------------- exercise: discounted visitation


def _visitation_reference(P_pi, rho0, gamma):
    eye = torch.eye(P_pi.shape[0], dtype=F64)
    return (1 - gamma) * torch.linalg.solve((eye - gamma * P_pi).T, rho0)


def _visitation_cases():
    g = torch.Generator().manual_seed(19)
    P = -torch.log(torch.rand(4, 4, generator=g, dtype=F64))
    P = P / P.sum(-1, keepdim=True)
    rho = torch.rand(4, generator=g, dtype=F64)
    rho = rho / rho.sum()
    cycle = torch.roll(torch.eye(3, dtype=F64), 1, dims=1)  # s → s + 1 (mod 3)
    start = torch.tensor([1.0, 0.0, 0.0], dtype=F64)
    chain = torch.tensor([[0.0, 1.0], [0.0, 1.0]], dtype=F64)  # s0 → s1, s1 stays
    cases = [
        ("a 3-state cycle s → s + 1 from state 0, γ = 0.5", (cycle, start, 0.5)),
        ("a random 4-state P_π (not symmetric), γ = 0.9", (P, rho, 0.9)),
        ("the same P_π with γ = 0: d is the start distribution", (P, rho, 0.0)),
        ("the same P_π with γ = 0.99", (P, rho, 0.99)),
        ("s0 → s1, which absorbs; start in s0, γ = 0.8", (chain, start[:2], 0.8)),
        ("one state", (torch.ones(1, 1, dtype=F64), torch.ones(1, dtype=F64), 0.7)),
    ]
    return [(label, args, _visitation_reference(*args)) for label, args in cases]


def check_visitation(fn: Callable) -> Passed:
    """Exercise: ``fn(P_pi, rho0, gamma)`` returns d^π [S] = (1 − γ) Σ_t γ^t Pr(s_t = s).

    ``P_pi[s, s']`` is the probability of moving from s to s' under π, ``rho0`` [S] the start
    distribution, 0 ≤ γ < 1.
    """
    return _run("discounted visitation", fn, _visitation_cases(), atol=1e-9)


# ---------------------------------------------------------------- exercise: clip fraction from KL


def _fraction_cases():
    cases = [
        ("KL = 0.01, ε = 0.2", (0.01, 0.2)),
        ("KL = 0.001, ε = 0.2", (0.001, 0.2)),
        ("KL = 0.05, ε = 0.2", (0.05, 0.2)),
        ("KL = 0.02, ε = 0.1", (0.02, 0.1)),
        ("KL = 0.5, ε = 0.3", (0.5, 0.3)),
        ("KL = 0 (the same policy)", (0.0, 0.2)),
    ]
    return [(label, args, gaussian_clip_fraction(*args)) for label, args in cases]


def check_clip_fraction(fn: Callable) -> Passed:
    """Exercise: ``fn(kl, clip_eps)`` returns the share of samples with |w − 1| > ε, a float.

    For a Gaussian policy whose mean moved and whose σ did not, at KL(old ‖ new) = ``kl``.
    """
    return _run("clip fraction from the KL", fn, _fraction_cases(), atol=1e-6)
