"""The exercise checkers (acbook.exercises): each accepts a right answer written from scratch and
rejects known-wrong answers with the message that names the mistake; and every chapter 1-8 has its
exercises, each solution after its exercise, folded, and required to pass its checker in CI."""

import math
import re
from pathlib import Path

import jupytext
import pytest
import torch

import acbook.exercises as E

ROOT = Path(__file__).resolve().parents[1]


def rejects(check, fn, *fragments):
    """The checker rejects ``fn`` and its message contains every fragment; returns the message."""
    verdict = check(fn, quiet=True)
    assert not verdict, f"{check.__name__} accepted a wrong answer: {verdict.message}"
    assert verdict.message.startswith("✗ ")
    for f in fragments:
        assert f in verdict.message, f"expected {f!r} in: {verdict.message}"
    return verdict.message


def accepts(check, fn):
    verdict = check(fn, quiet=True)
    assert verdict, verdict.message
    assert verdict.message.startswith("✓ ") and verdict.case is None
    return verdict


# ---------------------------------------------------------------- right answers, from scratch


def rtg_weights(rewards, baseline):
    weights, to_go = torch.empty_like(rewards), 0.0
    for t in reversed(range(len(rewards))):
        to_go = rewards[t] + to_go
        weights[t] = to_go - baseline
    return weights


def advantages_from_q(Q, pi):
    return Q - (pi * Q).sum(1, keepdim=True)


def q_from_v(P, R, V, gamma, terminal):
    Q = R + gamma * torch.einsum("sat,t->sa", P, V)
    Q[terminal] = 0.0
    return Q


def mc_targets(rewards, dones, gamma):
    G, to_go = torch.zeros_like(rewards), torch.zeros_like(rewards[0])
    for t in reversed(range(rewards.shape[0])):
        to_go = rewards[t] + gamma * (1 - dones[t]) * to_go
        G[t] = to_go
    return G


def mc_with_truncation(rewards, values, terminated, truncated, gamma):
    T = rewards.shape[0]
    G = torch.zeros_like(rewards)
    after = (1 - terminated[T - 1]) * values[T]
    for t in reversed(range(T)):
        if t < T - 1:
            stop = torch.clamp(terminated[t] + truncated[t], max=1)
            after = stop * (1 - terminated[t]) * values[t + 1] + (1 - stop) * G[t + 1]
        G[t] = rewards[t] + gamma * after
    return G


def td_targets(rewards, values, terminated, truncated, gamma):
    return rewards + gamma * (1 - terminated) * values[1:]


def gae_loop(rewards, values, terminated, truncated, gamma, lam):
    adv, running = torch.zeros_like(rewards), torch.zeros_like(rewards[0])
    for t in reversed(range(rewards.shape[0])):
        delta = rewards[t] + gamma * (1 - terminated[t]) * values[t + 1] - values[t]
        running = delta + gamma * lam * (1 - torch.clamp(terminated[t] + truncated[t], max=1)) * running
        adv[t] = running
    return adv


def compute_gae(rewards, values, dones, gamma=0.99, lam=0.95):
    return gae_loop(rewards, values, dones, torch.zeros_like(dones), gamma, lam)


def half_life(gamma):
    return math.inf if gamma == 1 else math.log(2) / -math.log(gamma)


def mc_variance(gamma, H):
    return float(H) if gamma == 1 else (1 - gamma ** (2 * H)) / (1 - gamma ** 2)


def actor_loss(log_prob, advantages, mask):
    return -(log_prob[mask] * advantages.detach()[mask]).mean()


def normalize(advantages, mask):
    valid = advantages[mask]
    out = (advantages - valid.mean()) / (valid.std() + 1e-8)
    return torch.where(mask, out, torch.zeros_like(out))


RIGHT = [(E.check_reward_to_go, rtg_weights), (E.check_advantages, advantages_from_q),
         (E.check_q_from_v, q_from_v), (E.check_mc_targets, mc_targets),
         (E.check_mc_with_truncation, mc_with_truncation), (E.check_td_targets, td_targets),
         (E.check_compute_gae, compute_gae), (E.check_gae, gae_loop), (E.check_half_life, half_life),
         (E.check_mc_variance, mc_variance), (E.check_actor_loss, actor_loss),
         (E.check_normalize_advantages, normalize)]


@pytest.mark.parametrize("check, fn", RIGHT, ids=[c.__name__ for c, _ in RIGHT])
def test_a_right_answer_passes(check, fn, capsys):
    verdict = accepts(check, fn)
    assert capsys.readouterr().out == ""  # quiet prints nothing
    check(fn)
    printed = capsys.readouterr().out
    assert " ".join(printed.split()) == verdict.message  # otherwise the message, wrapped
    assert max(len(line) for line in printed.splitlines()) <= 76
    assert verdict.require() is verdict


def test_every_checker_is_tested():
    assert {c.__name__ for c, _ in RIGHT} == {n for n in E.__all__ if n.startswith("check_")}


# ---------------------------------------------------------------- wrong answers, one family each


def test_reward_to_go_rejects_known_mistakes():
    rejects(E.check_reward_to_go, lambda r, b: r.sum().expand_as(r) - b, "the whole return", "case 3 of 6")
    rejects(E.check_reward_to_go, lambda r, b: r.cumsum(0) - b, "the reward so far")
    rejects(E.check_reward_to_go, lambda r, b: rtg_weights(r, 0.0), "the baseline is not subtracted")
    rejects(E.check_reward_to_go, lambda r, b: rtg_weights(r, b) - r, "leaves out r_t")


def test_advantages_rejects_known_mistakes():
    rejects(E.check_advantages, lambda Q, pi: Q - Q.max(1, keepdim=True).values, "a max over actions")
    rejects(E.check_advantages, lambda Q, pi: Q - Q.mean(1, keepdim=True), "not weighted by π",
            "a policy that never steps into the pit")
    # a missing keepdim: an error where S != A, silently wrong where S == A
    rejects(E.check_advantages, lambda Q, pi: Q - (pi * Q).sum(1), "it raised RuntimeError", "case 1 of 6")
    msg = rejects(E.check_advantages, lambda Q, pi: Q - (pi * Q).sum(1) if Q.shape[0] == Q.shape[1]
                  else advantages_from_q(Q, pi), "missing keepdim=True", "as many states as actions")
    assert "at s = " in msg
    rejects(E.check_advantages, lambda Q, pi: (pi * Q).sum(1, keepdim=True) - Q, "the sign is reversed")


def test_q_from_v_rejects_known_mistakes():
    rejects(E.check_q_from_v, lambda P, R_, V, g, term: q_from_v(P, R_, V, 1.0, term), "γ is left out", "γ = 0")
    rejects(E.check_q_from_v, lambda P, R_, V, g, term: R_ + g * P @ V, "terminal states keep",
            "a single action in every state, one terminal state")
    rejects(E.check_q_from_v, lambda P, R_, V, g, term: torch.where(term[:, None], 0.0, R_ + g * V[:, None]),
            "V(s) of the current state")


def test_mc_targets_rejects_known_mistakes():
    def uncut(r, d, g):
        return mc_targets(r, torch.zeros_like(d), g)

    def late(r, d, g):
        return mc_targets(r, torch.cat([d[1:], torch.zeros_like(d[:1])]), g)
    rejects(E.check_mc_targets, uncut, "leak in", "two episodes in one rollout")
    rejects(E.check_mc_targets, late, "one step late")
    rejects(E.check_mc_targets, lambda r, d, g: mc_targets(r.T, d.T, g).T, "time runs along the second axis", "[T, N]")
    rejects(E.check_mc_targets, lambda r, d, g: mc_targets(r, d, g)[None], "it returned shape [1, 1], expected [1]")


def test_mc_with_truncation_rejects_known_mistakes():
    rejects(E.check_mc_with_truncation, lambda r, v, te, tr, g: mc_targets(r, torch.clamp(te + tr, max=1), g),
            "nothing is bootstrapped", "truncated by a time limit")
    rejects(E.check_mc_with_truncation, lambda r, v, te, tr, g: mc_with_truncation(r, v, tr, te, g),
            "terminated and truncated are swapped", "case 1 of 9")
    rejects(E.check_mc_with_truncation,
            lambda r, v, te, tr, g: mc_with_truncation(r, torch.cat([v[:1], v[:-1]]), te, tr, g), "values[t] of the last step")


def test_td_targets_rejects_known_mistakes():
    rejects(E.check_td_targets, lambda r, v, te, tr, g: td_targets(r, v, torch.clamp(te + tr, max=1), tr, g),
            "truncation treated as termination", "case 2 of 9", "truncated = [1]")
    rejects(E.check_td_targets, lambda r, v, te, tr, g: td_targets(r, v, tr, te, g), "swapped", "case 1 of 9")
    rejects(E.check_td_targets, lambda r, v, te, tr, g: r + g * (1 - te) * v[:-1], "values[t] instead of values[t + 1]")
    rejects(E.check_td_targets, lambda r, v, te, tr, g: td_targets(r, v, te, tr, 1.0), "γ is left out")
    rejects(E.check_td_targets, lambda r, v, te, tr, g: r + g * (1 - te) * v, "it returned shape [2], expected [1]")
    rejects(E.check_td_targets, lambda r, v, te, tr, g: r + v[:, None], "it returned shape [2, 1], expected [1]")
    rejects(E.check_td_targets, lambda r, v, te, tr, g: torch.stack([r, v]), "it raised RuntimeError", "case 1 of 9")


def test_compute_gae_rejects_known_mistakes():
    rejects(E.check_compute_gae, _runs_on, "runs on through an episode end", "an episode end in the middle")
    rejects(E.check_compute_gae, lambda r, v, d, g, lam: compute_gae(r, v, d, g, 1.0), "λ is left out")
    rejects(E.check_compute_gae, _swapped, "values[t] and values[t + 1] are swapped", "case 1 of 8")


def _swapped(r, v, d, g, lam):
    adv, running = torch.zeros_like(r), torch.zeros_like(r[0])
    for t in reversed(range(r.shape[0])):
        running = r[t] + g * (1 - d[t]) * v[t] - v[t + 1] + g * lam * (1 - d[t]) * running
        adv[t] = running
    return adv


def _runs_on(r, v, d, g, lam):
    adv, running = torch.zeros_like(r), torch.zeros_like(r[0])
    for t in reversed(range(r.shape[0])):
        running = r[t] + g * (1 - d[t]) * v[t + 1] - v[t] + g * lam * running
        adv[t] = running
    return adv


def test_gae_rejects_known_mistakes():
    rejects(E.check_gae, lambda r, v, te, tr, g, lam: gae_loop(r, v, torch.clamp(te + tr, max=1), tr, g, lam),
            "truncation treated as termination", "one step, truncated")
    rejects(E.check_gae, lambda r, v, te, tr, g, lam: gae_loop(r, v, tr, te, g, lam), "swapped")
    rejects(E.check_gae, lambda r, v, te, tr, g, lam: gae_loop(r, v, te, torch.zeros_like(tr), g, lam),
            "runs on past a truncated step", "a truncated step in the middle")
    rejects(E.check_gae, lambda r, v, te, tr, g, lam: compute_gae(r, v, te, g, lam),  # the lecture's signature
            "runs on past a truncated step")


def test_half_life_rejects_known_mistakes():
    rejects(E.check_half_life, lambda g: 1 / (1 - g), "the effective horizon 1/(1 − γ)", "γ = 0.5")
    rejects(E.check_half_life, lambda g: math.log(2) / (1 - g), "a good approximation near γ = 1")
    rejects(E.check_half_life, lambda g: math.ceil(half_life(g)) if g < 1 else math.inf, "rounded up")
    rejects(E.check_half_life, lambda g: math.log(0.5) / math.log(g), "raised ZeroDivisionError", "γ = 1")
    rejects(E.check_half_life, lambda g: [half_life(g)] * 2, "expected one number")


def test_mc_variance_rejects_known_mistakes():
    rejects(E.check_mc_variance, lambda g, H: (1 - g ** H) / (1 - g), "the weights are not squared")
    rejects(E.check_mc_variance, lambda g, H: (1 - g ** (2 * H)) / (1 - g ** 2), "raised ZeroDivisionError",
            "γ = 1, H = 10")
    rejects(E.check_mc_variance, lambda g, H: float(H), "the discount is ignored")
    rejects(E.check_mc_variance, lambda g, H: mc_variance(g, H + 1), "one term too many")


def test_actor_loss_rejects_known_mistakes():
    rejects(E.check_actor_loss, lambda lp, a, m: (lp[m] * a.detach()[m]).mean(), "the sign is flipped")
    rejects(E.check_actor_loss, lambda lp, a, m: -(lp[m] * a.detach()[m]).sum(), "summed instead of averaged")
    rejects(E.check_actor_loss, lambda lp, a, m: -(lp * a.detach()).mean(), "the mask is ignored", "autoreset")
    rejects(E.check_actor_loss, lambda lp, a, m: -(lp * a.detach() * m).sum() / m.numel(), "divides by every step")
    rejects(E.check_actor_loss, lambda lp, a, m: -(lp[m] * a[m]).mean(), "gradient flows into the advantages")
    rejects(E.check_actor_loss, lambda lp, a, m: actor_loss(lp, a, m).item(), "no .item()")
    rejects(E.check_actor_loss, lambda lp, a, m: actor_loss(lp.detach(), a, m), "carries no gradient")


def test_normalize_advantages_rejects_known_mistakes():
    def per_column(a, m):
        if a.dim() == 1:
            return normalize(a, m)
        return torch.stack([normalize(a[:, j], m[:, j]) for j in range(a.shape[1])], 1)
    rejects(E.check_normalize_advantages, per_column, "each environment (column)", "[T, N]")
    rejects(E.check_normalize_advantages, lambda a, m: torch.where(m, normalize(a, torch.ones_like(m)), 0.0),
            "the masked steps enter the mean")
    rejects(E.check_normalize_advantages, lambda a, m: torch.where(
        m, (a - a[m].mean()) / (a[m].std(unbiased=False) + 1e-8), 0.0), "population standard deviation")
    rejects(E.check_normalize_advantages, lambda a, m: torch.where(m, (a - a[m].mean()) / a[m].std(), 0.0),
            "no 1e-8", "zero spread", "it returned nan")


# ---------------------------------------------------------------- the engine's own messages


def test_errors_none_and_in_place_changes_are_messages_not_tracebacks():
    def raises(r, v, te, tr, g):
        raise NotImplementedError("write me")

    def silent(r, v, te, tr, g):
        ...

    def in_place(r, v, te, tr, g):
        te += tr
        return td_targets(r, v, te, tr, g)
    rejects(E.check_td_targets, raises, "it raised NotImplementedError: write me", "case 1 of 9", "Inputs: rewards = [1]")
    rejects(E.check_td_targets, silent, "it returned None")
    rejects(E.check_td_targets, in_place, "changed its argument `terminated` in place")
    rejects(E.check_td_targets, lambda r, v, te, tr, g: "y", "not numbers")
    rejects(E.check_td_targets, 3.0, "needs your function itself")
    with pytest.raises(E.ExerciseFailed, match="truncated"):
        E.check_td_targets(lambda r, v, te, tr, g: td_targets(r, v, te + tr, tr, g), quiet=True).require()


def test_large_inputs_print_by_shape():
    msg = rejects(E.check_normalize_advantages, lambda a, m: normalize(a, m) if a.numel() < 100 else a, "[64, 8]")
    assert "a tensor of shape [64, 8]" in msg
# ---------------------------------------------------------------- the chapters' exercises

CHAPTERS = sorted(p for p in (ROOT / "book").glob("0[1-8]_*.md"))
START = re.compile(r"```\{(exercise|exercise-start)\}[^\n]*\n:label: ([\w-]+)")
SOLUTION = re.compile(r"```\{(solution|solution-start)\} ([\w-]+)\n((?::[^\n]*\n)*)")


def _cells(path):
    return jupytext.read(path).cells


@pytest.mark.parametrize("path", CHAPTERS, ids=[p.stem for p in CHAPTERS])
def test_each_chapter_has_two_exercises_and_a_checked_solution_after_each(path):
    cells = _cells(path)
    exercises, solutions = {}, {}
    for i, c in enumerate(cells):
        if c.cell_type == "markdown":
            exercises |= {m.group(2): (i, m.start()) for m in START.finditer(c.source)}
            for m in SOLUTION.finditer(c.source):
                solutions[m.group(2)] = (i, m.start())  # (cell, offset): the notebook's order
                assert ":class: dropdown" in m.group(3), f"{path.name}: solution to {m.group(2)} is not folded"
    assert len(exercises) >= 2, f"{path.name}: {len(exercises)} exercise(s)"
    assert set(solutions) == set(exercises), f"{path.name}: exercises {set(exercises)}, solutions {set(solutions)}"
    for label, i in exercises.items():
        assert solutions[label] > i, f"{path.name}: the solution to {label} comes before the exercise"
    code = [c.source for c in cells if c.cell_type == "code"]
    calls = [name for name in E.__all__ if name.startswith("check_") and any(f"{name}(" in s for s in code)]
    assert calls, f"{path.name}: no exercise calls a checker"
    for name in calls:  # each checker a solution calls is also required to pass, in a cell CI runs
        assert any(f"{name}(" in s and ".require()" in s for s in code), f"{path.name}: {name} is never required to pass"
