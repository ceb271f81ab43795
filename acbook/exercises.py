"""Graders for the book's exercises: run the reader's function on cases the reader does not see.

A checker takes the reader's function, calls it on a fixed set of cases (episode ends of both
kinds, ``[T]`` and ``[T, N]`` shapes, a single step, γ = 0 and γ = 1, ...), and compares each
answer with acbook's own implementation (``acbook.returns``, ``acbook.tabular``, ...) or with an
independent computation; no expected value is typed in. It prints one message: right on every case,
or the first case that fails, with its inputs, what came back and what was expected, and, where the
answer is what a common mistake gives, which mistake. A wrong answer, an exception or a wrong shape
never raises: the reader gets a message, not a traceback. Each checker returns a :class:`Verdict`,
true when every case passed; ``Verdict.require()`` raises instead, which is how the book's CI
insists that each printed solution passes its checker.

Inputs are float64 tensors, and episode-end flags are float tensors of 0s and 1s shaped like
``rewards`` (so ``1 - terminated`` works); a mask is a bool tensor. Arguments are passed by
position, in the order each checker's docstring gives. One checker per exercise, in chapter order.
"""

from __future__ import annotations

import math
import textwrap
import warnings
from dataclasses import dataclass, field
from typing import Callable

import torch

import acbook.losses as L
import acbook.returns as R
import acbook.tabular as tab
from acbook.validation import shape as _shape

__all__ = [
    "Verdict", "ExerciseFailed",
    "check_reward_to_go", "check_advantages", "check_q_from_v", "check_mc_targets",
    "check_mc_with_truncation", "check_td_targets", "check_compute_gae", "check_gae",
    "check_half_life", "check_mc_variance", "check_actor_loss", "check_normalize_advantages",
]

_F = torch.float64


class ExerciseFailed(AssertionError):
    """A solution that its checker rejects (raised by :meth:`Verdict.require`)."""


@dataclass(frozen=True)
class Verdict:
    """What a checker found: ``passed``, the printed ``message`` and the failing ``case`` (or None)."""

    passed: bool
    message: str
    case: str | None = None

    def __bool__(self) -> bool:
        return self.passed

    def __repr__(self) -> str:
        return self.message

    def _ipython_display_(self) -> None:
        """Nothing: the checker has printed its message already."""

    def require(self) -> "Verdict":
        """Raise :class:`ExerciseFailed` with the message unless every case passed."""
        if not self.passed:
            raise ExerciseFailed(self.message)
        return self


@dataclass(frozen=True)
class Case:
    """One hidden test: its description, the positional arguments, and the expected answer."""

    name: str
    args: tuple
    expected: object
    axes: tuple = ("t", "env")  # how an index into the answer is named in a message


@dataclass(frozen=True)
class Mistake:
    """A common wrong answer: what it does, and a function of the case's arguments computing it."""

    what: str
    answer: Callable


@dataclass(frozen=True)
class _Task:
    """A checker's fixed parts: argument names, cases, mistakes, what the cases cover, tolerances."""

    names: tuple
    cases: list
    mistakes: list = field(default_factory=list)
    covers: str = ""
    returns: str = "a tensor"
    rtol: float = 1e-5
    atol: float = 1e-6


# ---------------------------------------------------------------- the engine


def _t(x, dtype=_F) -> torch.Tensor:
    return torch.as_tensor(x, dtype=dtype)


def _num(x: float, digits: int = 6) -> str:
    x = float(x)
    if math.isfinite(x) and x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return f"{x:.{digits}g}"


def _show(x) -> str:
    """An argument as the message prints it: small tensors in full, large ones by their shape."""
    if isinstance(x, torch.Tensor):
        x = x.detach()
        if x.numel() > 16:
            return f"a tensor of shape {_shape(x)}"
        if x.dtype == torch.bool:
            x = x.to(torch.int64)
        if x.dim() == 0:
            return _num(x.item(), 4)

        def rows(v):
            return "[" + ", ".join(rows(u) if u.dim() else _num(u.item(), 4) for u in v) + "]"
        return rows(x)
    return _num(x, 4) if isinstance(x, (int, float)) and not isinstance(x, bool) else repr(x)


def _as_answer(out) -> torch.Tensor | str:
    """The reader's answer as a float64 tensor, or what is wrong with it in words."""
    if out is None:
        return "it returned None (is a `return` missing?)"
    try:
        if isinstance(out, torch.Tensor):
            return out.detach().to("cpu", _F)
        if isinstance(out, (list, tuple)):
            return torch.stack([torch.as_tensor(x, dtype=_F).reshape(()) for x in out]) if len(out) else _t([])
        return torch.as_tensor(out, dtype=_F)
    except (TypeError, ValueError, RuntimeError):
        return f"it returned a {type(out).__name__}, not numbers"


def _where(index: tuple, axes: tuple) -> str:
    """``at t = 1, env = 2 `` for an index into the answer (nothing for a single number)."""
    if not index:
        return ""
    return "at " + ", ".join(f"{a} = {i}" for a, i in zip(axes, index)) + " "


def _close(got: torch.Tensor, want: torch.Tensor, rtol: float, atol: float) -> torch.Tensor:
    return torch.isclose(got, want, rtol=rtol, atol=atol, equal_nan=True)


def _compare(out, want, task: _Task, axes: tuple) -> str | None:
    """None when ``out`` matches ``want``; otherwise the first difference, in words."""
    got = _as_answer(out)
    if isinstance(got, str):
        return got
    want = _t(want)
    if got.shape != want.shape:
        return f"it returned shape {_shape(got)}, expected {_shape(want)}"
    bad = ~_close(got, want, task.rtol, task.atol)
    if not bad.any():
        return None
    index = tuple(int(i) for i in bad.nonzero()[0]) if got.dim() else ()
    return f"{_where(index, axes)}it returned {_num(got[index])}, expected {_num(want[index])}"


def _fresh(a):
    """A copy the reader's function may not spoil: tensors cloned (leaves keep requires_grad)."""
    if isinstance(a, torch.Tensor):
        return a.detach().clone().requires_grad_(a.requires_grad)
    return a


def _call(fn, args):
    """fn(*args) with warnings silenced: (answer, None) or (None, what it raised)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return fn(*args), None
    except Exception as err:  # the reader's code: any error is a message, not a traceback
        text = str(err).strip().splitlines()
        return None, f"it raised {type(err).__name__}" + (f": {text[0]}" if text else "")


def _diagnose(out, case: Case, task: _Task) -> str:
    """The mistake whose answer the reader's matches on this case, as a hint (or nothing)."""
    got, want = _as_answer(out), _t(case.expected)
    if isinstance(got, str) or got.shape != want.shape:
        return ""
    for m in task.mistakes:
        wrong, err = _call(m.answer, tuple(_fresh(a) for a in case.args))
        wrong = _as_answer(wrong) if err is None else err
        if isinstance(wrong, str) or wrong.shape != want.shape:
            continue
        if not _close(wrong, want, task.rtol, task.atol).all() and _close(got, wrong, task.rtol, task.atol).all():
            return f" That is what you get when {m.what}."
    return ""


def _grade(fn, task: _Task, compare=None, quiet: bool = False) -> Verdict:
    """Run ``fn`` on every case of ``task``; print and return the verdict (see the module docstring)."""
    label = getattr(fn, "__name__", "your function")
    if not callable(fn):
        return _verdict(False, f"✗ the checker needs your function itself, got a {type(fn).__name__}", None, quiet)
    n = len(task.cases)
    for i, case in enumerate(task.cases, 1):
        args = tuple(_fresh(a) for a in case.args)
        out, problem = _call(fn, args)
        if problem is None:
            changed = [nm for nm, a, b in zip(task.names, args, case.args)
                       if isinstance(a, torch.Tensor) and not torch.equal(a.detach(), b.detach())]
            if changed:
                problem = f"it changed its argument `{changed[0]}` in place (leave the inputs as they are)"
        if problem is None:
            problem = (compare or _default_compare)(out, args, case, task)
        if problem is not None:
            inputs = ", ".join(f"{nm} = {_show(a)}" for nm, a in zip(task.names, case.args))
            hint = _diagnose(out, case, task) if out is not None else ""
            msg = (f"✗ {label} is wrong on case {i} of {n} ({case.name}): {problem}.{hint}"
                   f" Inputs: {inputs}. It should return {task.returns}.")
            return _verdict(False, msg, case.name, quiet)
    return _verdict(True, f"✓ {label} is right on all {n} cases ({task.covers}).", None, quiet)


def _default_compare(out, args, case: Case, task: _Task) -> str | None:
    return _compare(out, case.expected, task, case.axes)


def _verdict(passed: bool, message: str, case, quiet: bool) -> Verdict:
    if not quiet:  # wrapped to fit a notebook's or the book's column; the Verdict keeps one line
        print(textwrap.fill(message, 76, break_long_words=False, break_on_hyphens=False))
    return Verdict(passed, message, case)


def _random(gen: torch.Generator, *shape, scale: float = 1.0) -> torch.Tensor:
    """Rounded normal draws (two decimals), so a failing case prints readable numbers."""
    return (torch.randn(*shape, generator=gen, dtype=_F) * scale * 100).round() / 100


# ---------------------------------------------------------------- chapter 1: reward-to-go


def check_reward_to_go(fn, quiet: bool = False) -> Verdict:
    """Chapter 1. ``fn(rewards [T], baseline) -> [T]``: Σ_{t' ≥ t} r_t' − b at every step t (γ = 1)."""
    gen = torch.Generator().manual_seed(101)
    data = [("a single step", [4.0], 1.5), ("the reward only at the end", [0.0, 0.0, 6.0], 2.0),
            ("rewards along the way, some negative", [1.0, -3.0, 2.0, 5.0], 0.5),
            ("no baseline (b = 0)", [2.0, -1.0, 3.0], 0.0), ("a negative baseline", [1.0, 1.0], -2.0),
            ("twelve steps", _random(gen, 12, scale=3).tolist(), 1.25)]
    cases = [Case(name, (_t(r), b), R.reward_to_go(_t(r), gamma=1.0) - b, ("t",)) for name, r, b in data]
    rtg = lambda r: R.reward_to_go(r, gamma=1.0)  # noqa: E731
    mistakes = [
        Mistake("every step gets the whole return (the sum runs over all t', not t' ≥ t)",
                lambda r, b: r.sum().expand_as(r) - b),
        Mistake("the sum runs over t' ≤ t (the reward so far), not t' ≥ t", lambda r, b: r.cumsum(0) - b),
        Mistake("the sum starts at t + 1 and leaves out r_t itself", lambda r, b: rtg(r) - r - b),
        Mistake("the baseline is not subtracted", lambda r, b: rtg(r)),
        Mistake("the baseline is added instead of subtracted", lambda r, b: rtg(r) + b),
    ]
    task = _Task(("rewards", "baseline"), cases, mistakes, "one step, reward at the end, negative "
                 "rewards and baselines", "a tensor of shape [T]: the reward-to-go of each step minus b")
    return _grade(fn, task, quiet=quiet)


# ---------------------------------------------------------------- chapters 2-3: tabular


def _random_mdp(S: int, A: int, gen: torch.Generator, gamma: float = 0.9, terminal=()) -> tab.FiniteMDP:
    P = torch.softmax(2 * torch.randn(S, A, S, generator=gen, dtype=_F), -1)
    for s in terminal:
        P[s] = 0.0
        P[s, :, s] = 1.0
    return tab.FiniteMDP(P, _random(gen, S, A, scale=2), gamma=gamma, terminal=list(terminal))


def _random_policy(S: int, A: int, gen: torch.Generator) -> torch.Tensor:
    return torch.softmax(torch.randn(S, A, generator=gen, dtype=_F), -1)


def _tabular_cases() -> list:
    """(description, MDP, policy) for chapters 2 and 3: grids, random MDPs, edge shapes."""
    gen = torch.Generator().manual_seed(202)
    pit = tab.gridworld(2, 3, step_reward=-1.0, rewards={(0, 2): 10.0, (1, 1): -10.0},
                        terminals=[(0, 2), (1, 1)], slip=0.2, gamma=1.0)
    avoid = tab.policy_from_table(pit, {(0, 0): {"right": 0.5, "down": 0.5}, (0, 1): {"right": 0.7, "left": 0.3},
                                        (1, 0): "up", (1, 2): "up"}, default="up")
    one_hot = torch.eye(3, dtype=_F)[torch.tensor([2, 0, 1, 1, 0])]
    square = _random_mdp(3, 3, gen)
    lone = _random_mdp(4, 1, gen, gamma=0.8, terminal=[3])
    rand = _random_mdp(5, 4, gen, gamma=0.95, terminal=[4])
    return [
        ("a slippery 2×3 grid with a goal and a pit, uniform policy (γ = 1)", pit, tab.uniform_policy(pit)),
        ("the same grid, a policy that never steps into the pit", pit, avoid),
        ("a deterministic policy (one action per state), γ = 0.9", _random_mdp(5, 3, gen), one_hot),
        ("as many states as actions (3 × 3), a random policy", square, _random_policy(3, 3, gen)),
        ("a single action in every state, one terminal state", lone, tab.uniform_policy(lone)),
        ("a random 5-state MDP with a terminal state, γ = 0.95", rand, _random_policy(5, 4, gen)),
    ]


def check_advantages(fn, quiet: bool = False) -> Verdict:
    """Chapter 2. ``fn(Q [S, A], pi [S, A]) -> A [S, A]``: A^π(s, a) = Q^π(s, a) − Σ_a' π(a'|s) Q^π(s, a')."""
    cases = [Case(name, (tab.q_values(mdp, pi), pi), tab.advantages(mdp, pi), ("s", "a"))
             for name, mdp, pi in _tabular_cases()]

    def v(Q, pi):
        return (pi * Q).sum(-1, keepdim=True)
    mistakes = [
        Mistake("V is the best action's Q (a max over actions) instead of the average under π",
                lambda Q, pi: Q - Q.max(-1, keepdim=True).values),
        Mistake("V is the plain mean of Q over the actions, not weighted by π", lambda Q, pi: Q - Q.mean(-1, keepdim=True)),
        Mistake("V[s] is subtracted along the action axis (V[a] instead of V[s]: a missing keepdim=True)",
                lambda Q, pi: Q - (pi * Q).sum(-1)[None, :]),
        Mistake("the π-weighted sum runs over states instead of actions", lambda Q, pi: Q - (pi * Q).sum(0, keepdim=True)),
        Mistake("the sign is reversed (V − Q)", lambda Q, pi: v(Q, pi) - Q),
    ]
    task = _Task(("Q", "pi"), cases, mistakes, "stochastic and deterministic policies, an action π never "
                 "takes, S = A, a single action", "a tensor of shape [S, A]", rtol=1e-9, atol=1e-9)
    return _grade(fn, task, quiet=quiet)


def check_q_from_v(fn, quiet: bool = False) -> Verdict:
    """Chapter 3. ``fn(P [S, A, S], R [S, A], V [S], gamma, terminal [S] bool) -> Q [S, A]``:
    Q(s, a) = R(s, a) + γ Σ_s' P(s'|s, a) V(s'), and 0 in terminal states."""
    cases = []
    for name, mdp, pi in _tabular_cases():
        V = tab.policy_evaluation(mdp, pi)
        cases.append(Case(name, (mdp.P, mdp.R, V, mdp.gamma, mdp.terminal.clone()), tab.q_values(mdp, pi, V), ("s", "a")))
    zero = tab.FiniteMDP(cases[0].args[0], cases[0].args[1], gamma=0.0, terminal=cases[0].args[4])
    Vz = tab.policy_evaluation(zero, tab.uniform_policy(zero))
    cases.insert(2, Case("γ = 0 on the grid: Q is the expected reward of the step",
                         (zero.P, zero.R, Vz, 0.0, zero.terminal.clone()), tab.q_values(zero, tab.uniform_policy(zero), Vz),
                         ("s", "a")))

    def zeroed(Q, terminal):
        return torch.where(terminal[:, None], torch.zeros_like(Q), Q)
    mistakes = [
        Mistake("the discount γ is left out", lambda P, R_, V, g, term: zeroed(R_ + P @ V, term)),
        Mistake("terminal states keep R + γ P V instead of 0 (nothing follows a terminal state)",
                lambda P, R_, V, g, term: R_ + g * P @ V),
        Mistake("P is read as P[s', a, s] (the next state on the first axis)",
                lambda P, R_, V, g, term: zeroed(R_ + g * torch.einsum("tas,t->sa", P, V), term)),
        Mistake("V(s) of the current state stands in for V(s')", lambda P, R_, V, g, term: zeroed(R_ + g * V[:, None], term)),
    ]
    task = _Task(("P", "R", "V", "gamma", "terminal"), cases, mistakes, "γ = 1, 0.95, 0.9 and 0, terminal "
                 "states with rewards, S = A, a single action", "a tensor of shape [S, A]", rtol=1e-9, atol=1e-9)
    return _grade(fn, task, quiet=quiet)


# ---------------------------------------------------------------- chapter 4: Monte Carlo targets


def check_mc_targets(fn, quiet: bool = False) -> Verdict:
    """Chapter 4. ``fn(rewards, dones, gamma) -> [T] or [T, N]``: G_t = r_t + γ (1 − done_t) G_{t+1},
    G = 0 after the rollout's last step (no bootstrap). ``dones`` is float 0/1 like ``rewards``."""
    gen = torch.Generator().manual_seed(404)
    data = [
        ("one step that ends the episode", [2.0], [1], 0.9),
        ("one episode ending at the last step, γ = 1", [1.0, 3.0, 5.0], [0, 0, 1], 1.0),
        ("two episodes in one rollout", [1.0, 2.0, 3.0, 4.0, 5.0], [0, 1, 0, 0, 1], 0.5),
        ("a rollout that stops mid-episode (no done at the end)", [1.0, 1.0, 1.0], [0, 0, 0], 0.9),
        ("an episode that ends at the very first step", [5.0, 1.0, 1.0], [1, 0, 0], 0.9),
        ("γ = 0: each target is its own reward", [3.0, -1.0, 2.0], [0, 1, 0], 0.0),
        ("[T, N]: four environments whose episodes end at different steps", _random(gen, 6, 4).tolist(),
         [[0, 0, 1, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 1, 1, 0], [0, 0, 0, 0], [1, 0, 0, 0]], 0.9),
    ]
    cases = [Case(name, (_t(r), _t(d), g), R.mc_targets(_t(r), gamma=g, dones=_t(d))) for name, r, d, g in data]

    def late(r, d, g):  # the done of step t cuts the sum one step later
        keep = 1 - torch.cat([d[1:], torch.zeros_like(d[:1])])
        return R.discounted_cumsum(r, g * keep)
    mistakes = [
        Mistake("the sum does not stop at an episode end (the next episode's rewards leak in)",
                lambda r, d, g: R.mc_targets(r, gamma=g)),
        Mistake("the sum stops one step late (the done of step t + 1 cuts it after step t)", late),
        Mistake("the first reward is discounted too (γ^(k+1) instead of γ^k)", lambda r, d, g: g * R.mc_targets(r, g, d)),
        Mistake("time runs along the second axis (a [T, N] batch read as [N, T])",
                lambda r, d, g: R.mc_targets(r.T, g, d.T).T),
    ]
    task = _Task(("rewards", "dones", "gamma"), cases, mistakes, "one step, several episodes in one "
                 "rollout, a cut rollout, γ = 0 and 1, [T] and [T, N]", "a tensor shaped like rewards")
    return _grade(fn, task, quiet=quiet)


def _ends_cases(seed: int) -> list:
    """(description, rewards, values, terminated, truncated, gamma) with both kinds of episode end."""
    gen = torch.Generator().manual_seed(seed)
    r5, v6 = [1.0, 2.0, 3.0, 4.0, 5.0], [0.5, 1.5, 2.5, 3.5, 4.5, 5.5]
    return [
        ("one step, terminated", [1.0], [4.0, 9.0], [1], [0], 0.9),
        ("one step, truncated by a time limit", [1.0], [4.0, 9.0], [0], [1], 0.9),
        ("one step, the rollout ends with neither flag", [1.0], [4.0, 9.0], [0], [0], 0.9),
        ("a terminated step in the middle of the rollout", r5, v6, [0, 1, 0, 0, 0], [0, 0, 0, 0, 0], 0.9),
        ("a truncated step in the middle of the rollout", r5, v6, [0, 0, 0, 0, 0], [0, 1, 0, 0, 0], 0.9),
        ("a step both terminated and truncated (it counts as terminated)", r5, v6, [0, 0, 1, 0, 0], [0, 0, 1, 0, 0], 0.9),
        ("γ = 1, one episode terminated and the next truncated", r5, v6, [1, 0, 0, 0, 0], [0, 0, 0, 1, 0], 1.0),
        ("γ = 0", r5, v6, [0, 1, 0, 0, 0], [0, 0, 0, 1, 0], 0.0),
        ("[T, N]: three environments, terminations and truncations", _random(gen, 6, 3).tolist(),
         _random(gen, 7, 3, scale=5).tolist(), [[0, 0, 0], [1, 0, 0], [0, 0, 1], [0, 0, 0], [0, 1, 0], [0, 0, 0]],
         [[0, 0, 0], [0, 1, 0], [0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 0, 1]], 0.9),
    ]


def check_mc_with_truncation(fn, quiet: bool = False) -> Verdict:
    """Chapter 4. ``fn(rewards, values, terminated, truncated, gamma) -> [T] or [T, N]``: the
    discounted reward-to-go to the end of each episode, plus γ^k values[t_end + 1] where the
    episode was truncated at t_end, or cut by the rollout's end, rather than terminated."""
    cases = []
    for name, r, v, te, tr, g in _ends_cases(405):
        r, v, te, tr = _t(r), _t(v), _t(te), _t(tr)
        cases.append(Case(name, (r, v, te, tr, g), R.nstep_targets(r, v, te, tr, gamma=g, n=r.shape[0])))

    def nstep(r, v, te, tr, g):
        return R.nstep_targets(r, v, te, tr, gamma=g, n=r.shape[0])
    mistakes = [
        Mistake("nothing is bootstrapped (the plain Monte Carlo sum, which a time limit cuts short)",
                lambda r, v, te, tr, g: R.mc_targets(r, g, torch.clamp(te + tr, max=1))),
        Mistake("terminated and truncated are swapped", lambda r, v, te, tr, g: nstep(r, v, tr, te, g)),
        Mistake("a terminated episode bootstraps too", lambda r, v, te, tr, g: nstep(r, v, None, torch.clamp(te + tr, max=1), g)),
        Mistake("the bootstrap reads values[t] of the last step instead of values[t + 1]",
                lambda r, v, te, tr, g: nstep(r, torch.cat([v[:1], v[:-1]]), te, tr, g)),
        Mistake("truncation does not end the sum (the next episode's rewards leak in)",
                lambda r, v, te, tr, g: nstep(r, v, te, None, g)),
    ]
    task = _Task(("rewards", "values", "terminated", "truncated", "gamma"), cases, mistakes,
                 "terminated, truncated and cut episodes, both flags on one step, γ = 0 and 1, [T] and [T, N]",
                 "a tensor shaped like rewards")
    return _grade(fn, task, quiet=quiet)


# ---------------------------------------------------------------- chapter 5: TD targets


def check_td_targets(fn, quiet: bool = False) -> Verdict:
    """Chapter 5. ``fn(rewards, values, terminated, truncated, gamma) -> [T] or [T, N]``:
    y_t = r_t + γ (1 − terminated_t) values[t + 1]; a truncated step bootstraps."""
    cases = []
    for name, r, v, te, tr, g in _ends_cases(505):
        r, v, te, tr = _t(r), _t(v), _t(te), _t(tr)
        cases.append(Case(name, (r, v, te, tr, g), R.td_targets(r, v, te, gamma=g)))
    mistakes = [
        Mistake("a truncated step does not bootstrap (truncation treated as termination)",
                lambda r, v, te, tr, g: R.td_targets(r, v, torch.clamp(te + tr, max=1), g)),
        Mistake("terminated and truncated are swapped", lambda r, v, te, tr, g: R.td_targets(r, v, tr, g)),
        Mistake("a terminated step bootstraps too", lambda r, v, te, tr, g: R.td_targets(r, v, None, g)),
        Mistake("the bootstrap reads values[t] instead of values[t + 1]",
                lambda r, v, te, tr, g: r + g * (1 - te) * v[:-1]),
        Mistake("γ is left out of the bootstrap", lambda r, v, te, tr, g: R.td_targets(r, v, te, 1.0)),
    ]
    task = _Task(("rewards", "values", "terminated", "truncated", "gamma"), cases, mistakes,
                 "terminated and truncated steps, both flags on one step, γ = 0 and 1, [T] and [T, N]",
                 "a tensor shaped like rewards")
    return _grade(fn, task, quiet=quiet)


# ---------------------------------------------------------------- chapter 6: GAE


def check_compute_gae(fn, quiet: bool = False) -> Verdict:
    """Chapter 6, the lecture's signature. ``fn(rewards, values, dones, gamma, lam) -> [T] or [T, N]``:
    GAE advantages, where ``dones[t] = 1`` ends the episode at step t with no bootstrap."""
    gen = torch.Generator().manual_seed(606)
    r5, v6 = [1.0, -1.0, 2.0, 0.5, 3.0], [2.0, 1.0, 0.0, 4.0, 3.0, 6.0]
    data = [
        ("one step, no episode end", [1.0], [5.0, 6.0], [0], 0.99, 0.95),
        ("one step that ends the episode", [1.0], [5.0, 6.0], [1], 0.99, 0.95),
        ("three steps, no episode end", [2.0, 0.0, 1.0], [3.0, 4.0, 2.0, 7.0], [0, 0, 0], 0.9, 0.8),
        ("an episode end in the middle of the rollout", r5, v6, [0, 1, 0, 0, 0], 0.9, 0.8),
        ("λ = 0: the advantages are the TD errors", r5, v6, [0, 0, 1, 0, 0], 0.9, 0.0),
        ("λ = 1 and γ = 1: Monte Carlo returns minus values", r5, v6, [0, 0, 1, 0, 0], 1.0, 1.0),
        ("γ = 0", r5, v6, [0, 0, 0, 1, 0], 0.0, 0.95),
        ("[T, N]: three environments", _random(gen, 6, 3).tolist(), _random(gen, 7, 3, scale=4).tolist(),
         [[0, 0, 0], [1, 0, 0], [0, 0, 1], [0, 1, 0], [0, 0, 0], [0, 0, 0]], 0.99, 0.95),
    ]
    cases = [Case(name, (_t(r), _t(v), _t(d), g, lam), R.compute_gae(_t(r), _t(v), _t(d), g, lam))
             for name, r, v, d, g, lam in data]
    mistakes = [
        Mistake("the recursion runs on through an episode end ((1 − done) missing from γλ A_{t+1})",
                lambda r, v, d, g, lam: R.discounted_cumsum(R.td_errors(r, v, d, g), g * lam * torch.ones_like(r))),
        Mistake("δ bootstraps through an episode end ((1 − done) missing from γ V(s_{t+1}))",
                lambda r, v, d, g, lam: R.discounted_cumsum(R.td_errors(r, v, None, g), g * lam * (1 - d))),
        Mistake("λ is left out (A_t = δ_t + γ A_{t+1})", lambda r, v, d, g, lam: R.compute_gae(r, v, d, g, 1.0)),
        Mistake("values[t] and values[t + 1] are swapped in δ",
                lambda r, v, d, g, lam: R.discounted_cumsum(r + g * (1 - d) * v[:-1] - v[1:], g * lam * (1 - d))),
    ]
    task = _Task(("rewards", "values", "dones", "gamma", "lam"), cases, mistakes,
                 "one step, episode ends, λ = 0 and 1, γ = 0 and 1, [T] and [T, N]", "a tensor shaped like rewards")
    return _grade(fn, task, quiet=quiet)


def check_gae(fn, quiet: bool = False) -> Verdict:
    """Chapter 6. ``fn(rewards, values, terminated, truncated, gamma, lam) -> [T] or [T, N]``: GAE
    advantages; a terminated step does not bootstrap, a truncated one bootstraps from values[t + 1],
    and neither lets anything after it into the steps before it."""
    cases = []
    lams = [0.95, 0.95, 0.95, 0.8, 0.8, 0.9, 1.0, 0.5, 0.95]
    for (name, r, v, te, tr, g), lam in zip(_ends_cases(607), lams):
        r, v, te, tr = _t(r), _t(v), _t(te), _t(tr)
        cases.append(Case(name + f", λ = {lam:g}", (r, v, te, tr, g, lam), R.gae(r, v, te, tr, g, lam)[0]))
    r5, v6 = cases[4].args[0], cases[4].args[1]
    cases.insert(5, Case("λ = 0 with a truncated step: the TD errors", (r5, v6, _t([0] * 5), _t([0, 0, 1, 0, 0]), 0.9, 0.0),
                         R.gae(r5, v6, None, _t([0, 0, 1, 0, 0]), 0.9, 0.0)[0]))

    def adv(*a):
        return R.gae(*a)[0]
    mistakes = [
        Mistake("a truncated step does not bootstrap (truncation treated as termination)",
                lambda r, v, te, tr, g, lam: adv(r, v, torch.clamp(te + tr, max=1), None, g, lam)),
        Mistake("terminated and truncated are swapped", lambda r, v, te, tr, g, lam: adv(r, v, tr, te, g, lam)),
        Mistake("the recursion runs on past a truncated step (the next episode's errors leak in)",
                lambda r, v, te, tr, g, lam: adv(r, v, te, None, g, lam)),
        Mistake("a terminated step bootstraps too", lambda r, v, te, tr, g, lam: adv(r, v, None, torch.clamp(te + tr, max=1), g, lam)),
        Mistake("λ is left out (A_t = δ_t + γ A_{t+1})", lambda r, v, te, tr, g, lam: adv(r, v, te, tr, g, 1.0)),
    ]
    task = _Task(("rewards", "values", "terminated", "truncated", "gamma", "lam"), cases, mistakes,
                 "terminated and truncated steps, both flags on one step, λ = 0 and 1, γ = 0 and 1, [T] and [T, N]",
                 "a tensor shaped like rewards")
    return _grade(fn, task, quiet=quiet)


# ---------------------------------------------------------------- chapter 7: discounting


def _number(out) -> float | str:
    got = _as_answer(out)
    if isinstance(got, str):
        return got
    if got.numel() != 1:
        return f"it returned shape {_shape(got)}, expected one number"
    return float(got.reshape(()))


def check_half_life(fn, quiet: bool = False) -> Verdict:
    """Chapter 7. ``fn(gamma) -> float``: the k with γ^k = 1/2, a real number (math.inf for γ = 1)."""
    cases = [Case(f"γ = {g:g}", (g,), math.log(2) / -math.log(g) if g < 1 else math.inf, ())
             for g in (0.5, 0.9, 0.99, 0.999, 0.25, 0.95, 1.0)]
    cases[-1] = Case("γ = 1 (the weights never fall)", (1.0,), math.inf, ())
    mistakes = [
        Mistake("the effective horizon 1/(1 − γ) (the total weight) is returned, not the step where the "
                "weight halves", lambda g: 1 / (1 - g) if g < 1 else math.inf),
        Mistake("ln 2 / (1 − γ) is used: a good approximation near γ = 1, not the exact value",
                lambda g: math.log(2) / (1 - g) if g < 1 else math.inf),
        Mistake("the answer is rounded up to a whole number of steps (the exercise asks for the real k)",
                lambda g: float(math.ceil(math.log(2) / -math.log(g))) if g < 1 else math.inf),
        Mistake("ln(1/2) / ln γ is divided by +0.0 at γ = 1, giving −inf", lambda g: -math.inf),
    ]
    task = _Task(("gamma",), cases, mistakes, "γ from 0.25 to 0.999, and γ = 1", "one number, k with γ^k = 1/2",
                 rtol=1e-6, atol=0.0)

    def compare(out, args, case, task):
        got = _number(out)
        if isinstance(got, str):
            return got
        return _compare(got, case.expected, task, ())
    return _grade(fn, task, compare, quiet=quiet)


def check_mc_variance(fn, quiet: bool = False) -> Verdict:
    """Chapter 7. ``fn(gamma, H) -> float``: Var[Σ_{k<H} γ^k r_k] / σ² for independent rewards of
    variance σ², that is Σ_{k<H} γ^(2k). Expected values are sums, computed term by term."""
    data = [(0.99, 1000), (0.9, 10), (1.0, 10), (0.0, 5), (0.5, 1), (0.95, 0), (0.999, 2000)]
    names = {(1.0, 10): "γ = 1, H = 10 (no discount)", (0.0, 5): "γ = 0, H = 5 (only the first reward counts)",
             (0.95, 0): "H = 0 (no rewards)", (0.5, 1): "H = 1 (one reward)"}
    cases = [Case(names.get((g, H), f"γ = {g:g}, H = {H}"), (g, H),
                  R.discounted_return(torch.ones(H, dtype=_F), g * g).item(), ()) for g, H in data]
    mistakes = [
        Mistake("the weights are not squared: Σ γ^k is the factor of the mean, a variance adds γ^(2k)",
                lambda g, H: R.discounted_return(torch.ones(H, dtype=_F), g).item()),
        Mistake("the discount is ignored (H σ², as if γ = 1)", lambda g, H: float(H)),
        Mistake("the sum has one term too many (k ≤ H instead of k < H)",
                lambda g, H: R.discounted_return(torch.ones(H + 1, dtype=_F), g * g).item()),
        Mistake("the denominator is (1 − γ)² instead of 1 − γ²",
                lambda g, H: (1 - g ** (2 * H)) / (1 - g) ** 2 if g < 1 else float(H)),
    ]
    task = _Task(("gamma", "H"), cases, mistakes, "γ = 0, 0.5 to 0.999 and 1; H = 0, 1 and up to 2000",
                 "one number, Σ_{k<H} γ^(2k)", rtol=1e-9, atol=1e-12)

    def compare(out, args, case, task):
        got = _number(out)
        if isinstance(got, str):
            return got
        return _compare(got, case.expected, task, ())
    return _grade(fn, task, compare, quiet=quiet)


# ---------------------------------------------------------------- chapter 8: the actor's loss


def _batches(seed: int) -> list:
    """(description, advantages, mask) for chapter 8: [T] and [T, N] batches with autoreset steps."""
    gen = torch.Generator().manual_seed(seed)
    m = torch.ones(6, 4, dtype=torch.bool)
    m[2, 1] = m[4, 3] = False  # the steps after an episode end (NEXT_STEP autoreset)
    single = torch.zeros(5, dtype=torch.bool)
    single[3] = True
    return [
        ("[T] = [5], every step valid", _random(gen, 5, scale=2), torch.ones(5, dtype=torch.bool)),
        ("one step", _random(gen, 1, scale=2), torch.ones(1, dtype=torch.bool)),
        ("[T, N] = [6, 4] with two autoreset steps masked out", _random(gen, 6, 4, scale=2), m),
        ("every advantage positive (raw returns, no baseline)", _random(gen, 8, scale=2).abs() + 5, torch.ones(8, dtype=torch.bool)),
        ("a single valid step in the mask", _random(gen, 5, scale=2), single),
    ]


def check_actor_loss(fn, quiet: bool = False) -> Verdict:
    """Chapter 8. ``fn(log_prob, advantages, mask) -> scalar tensor``: the loss whose gradient
    descent is the policy-gradient ascent step, −mean over valid steps of log π(a|s) · Â, with the
    advantages held constant. Checks its value, its gradient with respect to ``log_prob``, and that
    no gradient reaches ``advantages``."""
    gen = torch.Generator().manual_seed(808)
    cases = []
    for name, adv, mask in _batches(808):
        lp = (-torch.rand(adv.shape, generator=gen, dtype=_F) * 2).requires_grad_(True)
        cases.append(Case(name, (lp, adv.clone().requires_grad_(True), mask),
                          L.policy_gradient_loss(lp.detach(), adv, mask).item()))

    def masked(x, mask):
        return x[mask]
    mistakes = [
        Mistake("the sign is flipped: minimizing +mean(log π · Â) makes the good actions less likely",
                lambda lp, a, m: masked(lp * a, m).mean()),
        Mistake("the terms are summed instead of averaged over the valid steps", lambda lp, a, m: -masked(lp * a, m).sum()),
        Mistake("the mask is ignored (the autoreset steps count)", lambda lp, a, m: -(lp * a).mean()),
        Mistake("the masked steps are zeroed but the mean divides by every step, not the valid ones",
                lambda lp, a, m: -(lp * a * m).sum() / m.numel()),
    ]
    task = _Task(("log_prob", "advantages", "mask"), cases, mistakes, "[T] and [T, N], masked autoreset "
                 "steps, one step, all-positive advantages; value, gradient and detached advantages",
                 "a 0-dim tensor that carries the gradient", rtol=1e-9, atol=1e-12)
    return _grade(fn, task, _compare_loss, quiet=quiet)


def _compare_loss(out, args, case: Case, task: _Task) -> str | None:
    """The value, then the gradient with respect to log_prob, then no gradient into the advantages."""
    lp, adv, mask = args
    if out is None:
        return _as_answer(out)
    if not isinstance(out, torch.Tensor):
        return (f"it returned a {type(out).__name__}; return the tensor itself (no .item()), so that "
                f"the loss can be differentiated")
    if out.numel() != 1:
        return f"it returned shape {_shape(out)}, expected a single number (a 0-dim tensor)"
    problem = _compare(out.detach().reshape(()), case.expected, task, ())
    if problem is not None:
        return problem
    if not out.requires_grad:
        return "the loss carries no gradient (was log_prob detached?)"
    out.reshape(()).backward()
    want = lp.detach().clone().requires_grad_(True)
    L.policy_gradient_loss(want, adv.detach(), mask).backward()
    if lp.grad is None or not bool(_close(lp.grad, want.grad, task.rtol, task.atol).all()):
        return "its value is right but its gradient with respect to log_prob is not"
    if adv.grad is not None and bool((adv.grad != 0).any()):
        return ("its value is right, but gradient flows into the advantages: detach them (Â is a "
                "constant for the actor; otherwise the actor's loss trains the critic)")
    return None


def check_normalize_advantages(fn, quiet: bool = False) -> Verdict:
    """Chapter 8. ``fn(advantages, mask) -> same shape``: (Â − mean) / (std + 1e-8) over the valid
    entries of the whole batch, with the sample standard deviation (n − 1, torch's default), and 0
    at the masked entries; as PPO normalizes a minibatch (``acbook.learners.ppo.normalized``).
    Every case has at least two valid entries."""
    from acbook.learners.ppo import normalized  # the learners are a layer above the math

    gen = torch.Generator().manual_seed(809)
    batches = [b for b in _batches(809) if int(b[2].sum()) >= 2]
    big = torch.rand(64, 8, generator=gen) > 0.05
    batches += [("every valid advantage equal (zero spread)", torch.full((4,), 2.5, dtype=_F), torch.ones(4, dtype=torch.bool)),
                ("two valid steps", _t([1.0, -2.0, 7.0]), torch.tensor([True, True, False])),
                ("[T, N] = [64, 8], a few masked steps", _random(gen, 64, 8, scale=3) + 1, big)]
    cases = [Case(name, (a, m), normalized(a, m)) for name, a, m in batches]

    def stats(a, m, unbiased=True):
        v = a[m]
        return v.mean(), v.std(unbiased=unbiased)
    mistakes = [
        Mistake("each environment (column) is normalized on its own, not the whole batch",
                lambda a, m: torch.stack([normalized(a[:, j], m[:, j]) for j in range(a.shape[1])], 1)),
        Mistake("the masked steps enter the mean and the standard deviation",
                lambda a, m: torch.where(m, normalized(a, torch.ones_like(m)), torch.zeros_like(a))),
        Mistake("the masked steps are not set to 0",
                lambda a, m: (a - stats(a, m)[0]) / (stats(a, m)[1] + 1e-8)),
        Mistake("the population standard deviation (divide by n) is used, not the sample one (n − 1)",
                lambda a, m: torch.where(m, (a - stats(a, m)[0]) / (stats(a, m, False)[1] + 1e-8), torch.zeros_like(a))),
        Mistake("there is no 1e-8 in the denominator, so equal advantages give 0/0",
                lambda a, m: torch.where(m, (a - stats(a, m)[0]) / stats(a, m)[1], torch.zeros_like(a))),
        Mistake("the advantages are centred but not scaled",
                lambda a, m: torch.where(m, a - stats(a, m)[0], torch.zeros_like(a))),
    ]
    task = _Task(("advantages", "mask"), cases, mistakes, "[T] and [T, N], masked steps, all-positive and "
                 "equal advantages, two valid steps", "a tensor shaped like advantages", rtol=1e-6, atol=1e-6)
    return _grade(fn, task, quiet=quiet)
