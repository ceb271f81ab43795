"""Graders for chapters 11 and 12's exercises, on the engine of :mod:`acbook.exercises`. See
chapter 11 and chapter 12, "Exercises".

Each checker runs the reader's function on cases the reader does not see, compares every answer
with an independent computation (a sorted cut for the trimmed mean, a step-by-step average over
the run for the age of replayed data) and prints one line: right on every case, or the first case
that fails, with its inputs and, where the answer is what a common mistake gives, which mistake.
It returns a :class:`~acbook.exercises.Verdict`; ``Verdict.require()`` raises for CI.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from acbook.exercises import Case, Mistake, Verdict, _compare, _grade, _number, _Task

__all__ = ["check_interquartile_mean", "check_replay_age"]

_F = torch.float64


def _number_compare(out, args, case, task):
    got = _number(out)
    if isinstance(got, str):
        return got
    return _compare(got, case.expected, task, ())


# ---------------------------------------------------------------- chapter 11: the IQM of n seeds


def _trimmed(x: torch.Tensor, cut: int) -> float:
    s = torch.sort(x).values
    n = s.numel()
    return float(s[cut:n - cut].mean()) if n - 2 * cut > 0 else math.nan


def check_interquartile_mean(fn, quiet: bool = False) -> Verdict:
    """Chapter 11. ``fn(scores [n]) -> float``: the 25% trimmed mean, floor(n/4) scores cut from
    each end of the sorted scores and the rest averaged (scipy.stats.trim_mean(x, 0.25), the
    convention of :func:`acbook.experiments.stats.iqm`)."""
    data = [
        ("one seed", [7.0]),
        ("three seeds: floor(3/4) = 0, nothing is cut", [3.0, 10.0, 50.0]),
        ("four seeds: one cut from each end", [1.0, 2.0, 3.0, 100.0]),
        ("five seeds, not sorted", [9.0, 1.0, 5.0, 3.0, 7.0]),
        ("eight seeds with ties", [4.0, 4.0, 1.0, 9.0, 4.0, 2.0, 30.0, 6.0]),
        ("ten seeds: two cut from each end", [12.0, -5.0, 3.5, 40.0, 7.0, 8.0, 2.0, 1000.0, 6.5, 9.0]),
        ("negative returns, seven seeds", [-120.0, -80.5, -300.0, -95.0, -10.0, -101.0, -99.0]),
    ]
    cases = [Case(name, (torch.tensor(x, dtype=_F),), _trimmed(torch.tensor(x, dtype=_F), len(x) // 4), ())
             for name, x in data]
    mistakes = [  # in this order, each is the first to match where it first goes wrong
        Mistake("the median is taken", lambda x: float(x.median()) if x.numel() % 2 else float(x.quantile(0.5))),
        Mistake("ceil(n/4) is cut from each end instead of floor(n/4)", lambda x: _trimmed(x, math.ceil(x.numel() / 4))),
        Mistake("nothing is cut (the plain mean: right only for fewer than 4 seeds)", lambda x: float(x.mean())),
        Mistake("the scores are cut before they are sorted (the first and last seeds, not the lowest and "
                "highest)", lambda x: float(x[x.numel() // 4: x.numel() - x.numel() // 4].mean())),
        Mistake("only the lowest quarter is cut", lambda x: float(torch.sort(x).values[x.numel() // 4:].mean())),
    ]
    task = _Task(("scores",), cases, mistakes, "1, 3, 4, 5, 7, 8 and 10 seeds, unsorted, ties, negative returns",
                 "one number: the mean of the sorted scores left after cutting floor(n/4) from each end",
                 rtol=1e-9, atol=1e-9)
    return _grade(fn, task, _number_compare, quiet=quiet)


# ---------------------------------------------------------------- chapter 12: the age of replayed data


def _age(capacity: int, utd: int, total_steps: int, learning_starts: int) -> float:
    """Mean over the draws of a run of (u − t): at env step u ≥ max(1, L), utd draws from the
    most recent min(u, capacity) transitions, ages 0 .. n − 1, so each draw's mean age is (n − 1)/2."""
    u = np.arange(max(1, learning_starts), total_steps + 1, dtype=np.float64)
    if u.size == 0:
        return math.nan
    return float(np.mean((np.minimum(u, capacity) - 1) / 2))


def check_replay_age(fn, quiet: bool = False) -> Verdict:
    """Chapter 12. ``fn(capacity, utd, total_steps, learning_starts) -> float``: the mean age, in
    environment steps, of the transitions a SAC-style run draws from its replay buffer.

    At env step u = 1, 2, ..., total_steps the run stores one transition; from u = learning_starts on
    (from u = 1 if learning_starts is 0) it then draws utd minibatches, each uniformly from the most
    recent min(u, capacity) transitions. A transition stored at step t and drawn at step u has age
    u − t (0 for the one just stored). The answer averages the age over every draw of the run."""
    data = [
        ("a buffer that never fills, UTD 1, learning from the first step", (1000, 1, 200, 0)),
        ("the buffer fills a third of the way through", (100, 1, 300, 0)),
        ("learning starts at step 50", (100, 1, 300, 50)),
        ("UTD 20 (REDQ's ratio)", (100, 20, 300, 10)),
        ("a buffer smaller than learning_starts", (50, 1, 400, 100)),
        ("a buffer of one transition", (1, 1, 100, 0)),
        ("sac-humanoid's short run: 1M capacity, 200k steps, 5k random steps", (1_000_000, 1, 200_000, 5_000)),
    ]
    cases = [Case(name, args, _age(*args), ()) for name, args in data]
    mistakes = [
        Mistake("the age is multiplied by the UTD ratio (that counts gradient steps, not env steps)",
                lambda B, k, T, L: k * _age(B, k, T, L)),
        Mistake("the buffer is taken as full from the start (every draw has mean age (capacity − 1)/2)",
                lambda B, k, T, L: (B - 1) / 2),
        Mistake("the ages run from 1, not 0 (the transition just stored has age 0)",
                lambda B, k, T, L: _age(B, k, T, L) + 0.5),
        Mistake("learning_starts is ignored (the draws are averaged from step 1)",
                lambda B, k, T, L: _age(B, k, T, 0)),
        Mistake("only the last step's draws are averaged", lambda B, k, T, L: (min(T, B) - 1) / 2),
    ]
    task = _Task(("capacity", "utd", "total_steps", "learning_starts"), cases, mistakes,
                 "a buffer that fills and one that never does, learning_starts, UTD 20, capacity 1, "
                 "sac-humanoid's short run", "one number: the mean age of a drawn transition, in env steps",
                 rtol=1e-6, atol=1e-9)
    return _grade(fn, task, _number_compare, quiet=quiet)
