"""Tests for acbook.chains: the chain and hallway MDPs, vectorized sampling, the empirical model.

Expected values come from the lecture (9, 8, 5; 6 for the hallway), from closed forms derived by
hand in the comments, or from plain loops in this file. Statistical tests use fixed seeds and a
tolerance of 5 standard errors.
"""

import math

import numpy as np
import pytest
import torch

from acbook.chains import chain, empirical_mdp, hallway, sample_episodes, sample_step
from acbook.returns import mc_targets
from acbook.tabular import policy_evaluation, uniform_policy


def gen(seed=0):
    return torch.Generator().manual_seed(seed)


def one_action(mdp):
    return uniform_policy(mdp)


# ---------------------------------------------------------------- the MDPs


def test_chain_values_are_the_lecture_targets():
    mdp = chain()
    assert mdp.states == ("A", "B", "C", "end")
    np.testing.assert_allclose(policy_evaluation(mdp, one_action(mdp)).numpy(), [9, 8, 5, 0])


def test_chain_with_skips_matches_the_hand_computation():
    p = 0.25
    # V(C) = 5; V(B) = 3 + (1-p) 5 + p 0; V(A) = 1 + (1-p) V(B) + p V(C)
    vc = 5.0
    vb = 3 + (1 - p) * vc
    va = 1 + (1 - p) * vb + p * vc
    mdp = chain(skip=p)
    np.testing.assert_allclose(policy_evaluation(mdp, one_action(mdp)).numpy(), [va, vb, vc, 0], atol=1e-12)


def test_hallway_values():
    mdp = hallway()
    np.testing.assert_allclose(policy_evaluation(mdp, one_action(mdp)).numpy(), [6, 7, 8, 9, 10, 0, 0])
    p, fall = 0.2, -10.0
    # V(s4) = 9; V(s3) = (1-p)(-1 + 9) + p * fall; V(s2) = -1 + V(s3); V(s1) = -2 + V(s3)
    v3 = (1 - p) * 8 + p * fall
    mdp = hallway(p_fall=p, fall_reward=fall)
    np.testing.assert_allclose(policy_evaluation(mdp, one_action(mdp)).numpy(),
                               [v3 - 2, v3 - 1, v3, 9, 10, 0, 0], atol=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    (dict(skip=1.5), "skip"), (dict(rewards=[]), "rewards"), (dict(labels=("A",)), "labels"),
])
def test_chain_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        chain(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(p_fall=-0.1), "p_fall"), (dict(fall_step=0), "fall_step"), (dict(fall_step=6), r"\[1, 5\]"),
])
def test_hallway_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        hallway(**kwargs)


# ---------------------------------------------------------------- sampling


def test_deterministic_chain_episodes():
    mdp = chain()
    ep = sample_episodes(mdp, one_action(mdp), "A", 7, gen())
    assert ep.rewards.shape == (3, 7) and ep.states.shape == (4, 7)
    assert torch.all(ep.rewards == torch.tensor([1.0, 3, 5])[:, None])
    assert ep.terminated[-1].all() and not ep.terminated[:-1].any() and not ep.truncated.any()
    assert ep.lengths.tolist() == [3] * 7
    assert torch.all(mc_targets(ep.rewards, 1.0, dones=ep.terminated) == torch.tensor([9.0, 8, 5])[:, None])


def test_hallway_falls_at_the_right_rate_and_pads_after_the_end():
    p, n = 0.3, 20_000
    mdp = hallway(p_fall=p)
    ep = sample_episodes(mdp, one_action(mdp), "s1", n, gen(1))
    fell = ep.states[3] == mdp.state_index("fallen")
    assert abs(fell.double().mean().item() - p) < 5 * math.sqrt(p * (1 - p) / n)
    # a fallen episode has 3 steps, ends terminated at step 2 (0-based) and has zero reward after
    assert torch.all(ep.lengths[fell] == 3) and torch.all(ep.lengths[~fell] == 5)
    assert ep.terminated[2, fell].all() and torch.all(ep.rewards[3:, fell] == 0)
    assert torch.all(ep.rewards[2, fell] == -10) and torch.all(ep.rewards[4, ~fell] == 10)
    assert not ep.valid[3:, fell].any()
    assert torch.all(ep.states[4:, fell] == mdp.state_index("fallen"))


def test_monte_carlo_returns_estimate_the_values():
    mdp = hallway(p_fall=0.2)
    n, sigma = 20_000, 1.0
    ep = sample_episodes(mdp, one_action(mdp), "s1", n, gen(2), reward_noise=sigma)
    G = mc_targets(ep.rewards, 1.0, dones=ep.terminated)[0]
    # Var G(s1) = Var(deterministic part) + sigma^2 E[steps] = 0.2*0.8*18^2 + sigma^2 (0.8*5 + 0.2*3)
    var = 0.2 * 0.8 * 18**2 + sigma**2 * 4.6
    assert abs(G.mean().item() - 2.4) < 5 * math.sqrt(var / n)
    assert abs(G.var().item() - var) < 0.1 * var


def test_reward_noise_has_the_requested_spread():
    mdp = chain()
    n = 20_000
    r, s2 = sample_step(mdp, torch.zeros(n, dtype=torch.long), torch.zeros(n, dtype=torch.long), gen(3),
                        reward_noise=2.0)
    assert torch.all(s2 == 1)
    assert abs(r.mean().item() - 1.0) < 5 * 2.0 / math.sqrt(n)
    assert abs(r.std().item() - 2.0) < 5 * 2.0 / math.sqrt(2 * n)


def test_sample_step_frequencies_follow_P():
    mdp = chain(skip=0.4)
    n = 20_000
    _, s2 = sample_step(mdp, torch.zeros(n, dtype=torch.long), torch.zeros(n, dtype=torch.long), gen(4))
    freq = torch.bincount(s2, minlength=4).double() / n
    np.testing.assert_allclose(freq.numpy(), [0, 0.6, 0.4, 0], atol=5 * math.sqrt(0.24 / n))


def test_sample_step_uses_next_state_rewards():
    mdp = hallway(p_fall=0.5, fall_reward=-7.0)
    n = 2_000
    s3 = torch.full((n,), 2)
    r, s2 = sample_step(mdp, s3, torch.zeros(n, dtype=torch.long), gen(5))
    assert torch.all(r[s2 == mdp.state_index("fallen")] == -7.0)
    assert torch.all(r[s2 == mdp.state_index("s4")] == -1.0)


def test_max_steps_truncates():
    mdp = hallway()
    ep = sample_episodes(mdp, one_action(mdp), "s1", 3, gen(), max_steps=2)
    assert ep.rewards.shape == (2, 3)
    assert ep.truncated[-1].all() and not ep.terminated.any()
    assert sample_episodes(mdp, one_action(mdp), "s1", 3, gen(), max_steps=0).rewards.shape == (0, 3)


def test_sampling_is_reproducible():
    mdp = hallway(p_fall=0.5)
    a = sample_episodes(mdp, one_action(mdp), "s1", 50, gen(9), reward_noise=1.0)
    b = sample_episodes(mdp, one_action(mdp), "s1", 50, gen(9), reward_noise=1.0)
    assert torch.equal(a.rewards, b.rewards) and torch.equal(a.states, b.states)


def test_transitions_flatten_the_steps_that_happened():
    mdp = hallway(p_fall=0.5)
    ep = sample_episodes(mdp, one_action(mdp), "s1", 40, gen(6))
    s, a, r, s2, term = ep.transitions()
    assert s.shape[0] == int(ep.lengths.sum())
    assert int(term.sum()) == 40  # every episode ends exactly once
    assert not mdp.terminal[s].any()


def test_sampling_rejects_bad_input():
    mdp = chain()
    with pytest.raises(ValueError, match=r"pi must have shape \[S, A\] = \[4, 1\]"):
        sample_episodes(mdp, torch.ones(4, 2) / 2, "A", 3)
    with pytest.raises(ValueError, match="num"):
        sample_episodes(mdp, one_action(mdp), "A", 0)
    with pytest.raises(ValueError, match=r"states must lie in \[0, 3\]"):
        sample_step(mdp, torch.tensor([4]), torch.tensor([0]))
    with pytest.raises(ValueError, match="reward_noise"):
        sample_step(mdp, torch.tensor([0]), torch.tensor([0]), reward_noise=-1.0)


# ---------------------------------------------------------------- empirical model


def test_empirical_mdp_counts_a_hand_written_batch():
    mdp = chain(skip=0.5)  # A, B, C, end
    s = torch.tensor([0, 0, 0, 0, 1])
    a = torch.zeros(5, dtype=torch.long)
    r = torch.tensor([1.0, 2.0, 3.0, 6.0, 4.0])
    s2 = torch.tensor([1, 1, 1, 2, 3])
    m = empirical_mdp(mdp, s, a, r, s2)
    np.testing.assert_allclose(m.P[0, 0].numpy(), [0, 0.75, 0.25, 0])
    np.testing.assert_allclose(m.R[:, 0].numpy(), [3.0, 4.0, 0.0, 0.0])
    np.testing.assert_allclose(m.P[2, 0].numpy(), [0, 0, 1, 0])  # C never seen: self-loop
    assert m.terminal.tolist() == mdp.terminal.tolist() and m.gamma == mdp.gamma
