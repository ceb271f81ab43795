"""acbook.trust_region and tabular's visitation (chapter 9): the performance-difference lemma, the
surrogate's first-order agreement, TRPO's bound, the natural gradient, the clip's g form."""

import math

import pytest
import torch
from torch.func import vmap

import acbook.trust_region as T
from acbook.baselines import score_matrix
from acbook.importance import kl_divergence
from acbook.losses import ppo_clip_loss
from acbook.tabular import (FiniteMDP, advantages, discounted_visitation, expected_return, gridworld,
                            policy_evaluation, random_mdp, reward_vector, transition_matrix, uniform_policy)

F64 = torch.float64


def setting(seed, S=5, A=3, gamma=0.9):
    mdp = random_mdp(S, A, gamma=gamma, seed=seed)
    g = torch.Generator().manual_seed(1000 + seed)
    logits = torch.randn(S, A, generator=g, dtype=F64)
    rho0 = torch.softmax(torch.randn(S, generator=g, dtype=F64), -1)
    return mdp, logits, rho0, g


# ---------------------------------------------------------------- visitation and return


def test_random_mdp_is_reproducible_and_valid():
    a, b = random_mdp(4, 2, gamma=0.8, seed=3), random_mdp(4, 2, gamma=0.8, seed=3)
    assert torch.equal(a.P, b.P) and torch.equal(a.R, b.R)
    assert not torch.equal(a.P, random_mdp(4, 2, gamma=0.8, seed=4).P)
    assert torch.allclose(a.P.sum(-1), torch.ones(4, 2, dtype=F64))


@pytest.mark.parametrize("seed", range(3))
def test_visitation_is_the_discounted_power_series(seed):
    mdp, logits, rho0, _ = setting(seed)
    pi = torch.softmax(logits, -1)
    d = discounted_visitation(mdp, pi, rho0)
    P, x, series = transition_matrix(mdp, pi), rho0.clone(), torch.zeros_like(rho0)
    for t in range(600):
        series += mdp.gamma ** t * x
        x = x @ P
    assert torch.allclose(d, (1 - mdp.gamma) * series, atol=1e-12)
    assert d.sum().item() == pytest.approx(1.0, abs=1e-12)
    # J two ways: ρ0 · V and the visitation-weighted reward
    J = expected_return(mdp, pi, rho0)
    assert J.item() == pytest.approx((rho0 @ policy_evaluation(mdp, pi)).item(), abs=1e-12)
    assert J.item() == pytest.approx((d @ reward_vector(mdp, pi)).item() / (1 - mdp.gamma), abs=1e-12)


def test_visitation_gamma_zero_is_the_start_distribution():
    mdp = random_mdp(3, 2, gamma=0.0, seed=1)
    rho0 = torch.tensor([0.2, 0.3, 0.5], dtype=F64)
    assert torch.allclose(discounted_visitation(mdp, uniform_policy(mdp), rho0), rho0)


def test_visitation_terminal_states_absorb():
    # a corridor of 3 cells, the right one terminal; its rows of P are replaced by a self-loop
    mdp = gridworld(1, 3, step_reward=-1.0, terminals=[(0, 2)], gamma=0.9)
    pi = torch.zeros(3, 4, dtype=F64)
    pi[:, 3] = 1.0  # always right
    rho0 = torch.tensor([1.0, 0.0, 0.0], dtype=F64)
    d = discounted_visitation(mdp, pi, rho0)
    assert torch.allclose(d, torch.tensor([0.1, 0.09, 0.81], dtype=F64), atol=1e-12)
    J = expected_return(mdp, pi, rho0)
    assert J.item() == pytest.approx(-1.9, abs=1e-12)
    assert J.item() == pytest.approx((d @ reward_vector(mdp, pi)).item() / 0.1, abs=1e-12)


def test_visitation_refuses_gamma_one_and_bad_starts():
    mdp = random_mdp(3, 2, gamma=1.0, seed=0)
    with pytest.raises(ValueError, match="gamma < 1"):
        discounted_visitation(mdp, uniform_policy(mdp), torch.full((3,), 1 / 3, dtype=F64))
    mdp = random_mdp(3, 2, gamma=0.9, seed=0)
    with pytest.raises(ValueError, match=r"rho0 must have shape \[S\] = \[3\]"):
        expected_return(mdp, uniform_policy(mdp), torch.ones(2, dtype=F64) / 2)
    with pytest.raises(ValueError, match=r"rho0 must be a distribution over states \(>= 0, sums to 1\), got \[1.0, 1.0, 1.0\]"):
        discounted_visitation(mdp, uniform_policy(mdp), torch.ones(3, dtype=F64))


# ---------------------------------------------------------------- the lemma and the surrogate


@pytest.mark.parametrize("seed", range(3))
def test_performance_difference_lemma_is_exact(seed):
    mdp, logits, rho0, g = setting(seed)
    pi = torch.softmax(logits, -1)
    for scale in (0.01, 0.3, 3.0):
        pi_new = torch.softmax(logits + scale * torch.randn(5, 3, generator=g, dtype=F64), -1)
        true = expected_return(mdp, pi_new, rho0) - expected_return(mdp, pi, rho0)
        assert T.performance_difference(mdp, pi, pi_new, rho0).item() == pytest.approx(true.item(), abs=1e-12)


def test_performance_difference_with_terminal_states():
    mdp = gridworld(2, 3, step_reward=-0.1, rewards={(0, 2): 1.0}, terminals=[(0, 2)], slip=0.2, gamma=0.9)
    rho0 = torch.full((6,), 1 / 6, dtype=F64)
    g = torch.Generator().manual_seed(0)
    pi, pi_new = (torch.softmax(torch.randn(6, 4, generator=g, dtype=F64), -1) for _ in range(2))
    true = expected_return(mdp, pi_new, rho0) - expected_return(mdp, pi, rho0)
    assert T.performance_difference(mdp, pi, pi_new, rho0).item() == pytest.approx(true.item(), abs=1e-12)


def test_surrogate_agrees_to_first_order():
    mdp, logits, rho0, g = setting(0)
    pi = torch.softmax(logits, -1)
    assert T.surrogate(mdp, pi, pi, rho0).item() == pytest.approx(expected_return(mdp, pi, rho0).item(), abs=1e-12)
    theta = logits.clone().requires_grad_(True)
    (g_J,) = torch.autograd.grad(expected_return(mdp, torch.softmax(theta, -1), rho0), theta)
    (g_L,) = torch.autograd.grad(T.surrogate(mdp, pi, torch.softmax(theta, -1), rho0), theta)
    assert torch.allclose(g_J, g_L, atol=1e-12)
    # the error is second order: halving the step quarters it
    z = torch.randn(5, 3, generator=g, dtype=F64)

    def err(t):
        p = torch.softmax(logits + t * z, -1)
        return (expected_return(mdp, p, rho0) - T.surrogate(mdp, pi, p, rho0)).abs().item()

    assert err(1e-3) / err(5e-4) == pytest.approx(4.0, rel=0.01)


@pytest.mark.parametrize("seed", range(3))
def test_trpo_bound_holds_on_random_policies(seed):
    mdp, logits, rho0, g = setting(seed)
    pi = torch.softmax(logits, -1)
    C = T.trpo_coefficient(mdp, pi)
    eps = advantages(mdp, pi).abs().max()
    assert C.item() == pytest.approx(4 * eps.item() * 0.9 / 0.01)
    for t in torch.logspace(-3, 0.5, 40, dtype=F64):
        pi_new = torch.softmax(logits + t * torch.randn(5, 3, generator=g, dtype=F64), -1)
        J_new = expected_return(mdp, pi_new, rho0)
        L = T.surrogate(mdp, pi, pi_new, rho0)
        alpha = T.max_tv(pi, pi_new)
        assert (J_new - L).abs() <= C * alpha ** 2 + 1e-12  # the two-sided form of the proof
        assert J_new >= T.trpo_bound(mdp, pi, pi_new, rho0) - 1e-12
        assert alpha ** 2 <= T.max_kl(pi, pi_new) / 2 + 1e-15  # Pinsker


def test_kl_per_state():
    g = torch.Generator().manual_seed(2)
    pi, pi_new = (torch.softmax(torch.randn(4, 3, generator=g, dtype=F64), -1) for _ in range(2))
    per = T.kl_per_state(pi, pi_new)
    assert torch.allclose(per, torch.stack([kl_divergence(p, q) for p, q in zip(pi, pi_new)]), atol=1e-14)
    assert T.max_kl(pi, pi) == 0
    gap = pi_new.clone()
    gap[1] = torch.tensor([0.0, 0.5, 0.5], dtype=F64)
    assert math.isinf(T.max_kl(pi, gap).item())
    with pytest.raises(ValueError, match="one shape"):
        T.kl_per_state(pi, pi_new[:2])


def test_gamma_one_is_refused():
    mdp = gridworld(1, 2, terminals=[(0, 1)], gamma=1.0)
    pi = uniform_policy(mdp)
    with pytest.raises(ValueError, match="gamma < 1"):
        T.trpo_coefficient(mdp, pi)


# ---------------------------------------------------------------- the natural gradient


def _logits_policy(theta):
    return torch.log_softmax(torch.cat([theta, torch.zeros(1, dtype=F64)]), -1)


def _prob_policy(p):
    return torch.log(torch.cat([p, (1 - p.sum())[None]]))


def test_fisher_is_the_kl_hessian_and_softmax_closed_form():
    theta = torch.tensor([-1.0, 0.5], dtype=F64)
    p = _logits_policy(theta).exp()
    F = T.fisher_matrix(p, score_matrix(_logits_policy, theta))
    assert torch.allclose(F, torch.diag(p[:2]) - torch.outer(p[:2], p[:2]), atol=1e-15)
    H = torch.autograd.functional.hessian(lambda th: (p * (p.log() - _logits_policy(th))).sum(), theta)
    assert torch.allclose(H, F, atol=1e-14)


def test_natural_gradient_of_a_softmax_bandit_is_the_value_gap():
    q = torch.tensor([1.0, 0.5, 0.0], dtype=F64)
    for theta in ([-1.0, 0.5], [3.0, -2.0]):
        theta = torch.tensor(theta, dtype=F64)
        p = _logits_policy(theta).exp()
        nat, g = T.natural_gradient(p, score_matrix(_logits_policy, theta), q)
        assert torch.allclose(nat, q[:2] - q[2], atol=1e-10)
        assert torch.allclose(g, p[:2] * (q[:2] - p @ q), atol=1e-14)


def test_natural_gradient_is_invariant_to_reparametrization():
    q = torch.tensor([1.0, 0.5, 0.0], dtype=F64)
    theta = torch.tensor([-1.0, 0.5], dtype=F64)
    p = _logits_policy(theta).exp()
    probs_of_theta = torch.autograd.functional.jacobian(lambda th: _logits_policy(th).exp(), theta)
    probs_of_p = torch.autograd.functional.jacobian(lambda x: _prob_policy(x).exp(), p[:2])
    nat_t, g_t = T.natural_gradient(p, score_matrix(_logits_policy, theta), q)
    nat_p, g_p = T.natural_gradient(p, score_matrix(_prob_policy, p[:2]), q)
    assert torch.allclose(probs_of_theta @ nat_t, probs_of_p @ nat_p, atol=1e-12)
    assert not torch.allclose(probs_of_theta @ g_t, probs_of_p @ g_p, atol=1e-3)


# ---------------------------------------------------------------- the clip, the KL penalty


def test_clip_g_form_equals_ppo_clip_loss_on_a_grid():
    eps = 0.2
    w = torch.linspace(0.05, 3.0, 60, dtype=F64)
    a = torch.linspace(-3.0, 3.0, 13, dtype=F64)
    W, Adv = (x.reshape(-1) for x in torch.meshgrid(w, a, indexing="ij"))
    per = vmap(lambda n, o, ad: -ppo_clip_loss(n[None], o[None], ad[None], eps))(W.log(), torch.zeros_like(W), Adv)
    assert torch.allclose(per, torch.minimum(W * Adv, T.clip_g(Adv, eps)), atol=1e-13)
    assert (per <= W * Adv + 1e-13).all()


@pytest.mark.parametrize("kl, expected", [(0.001, 0.5), (0.0066, 0.5), (0.01, 1.0), (0.015, 1.0),
                                          (0.0151, 2.0), (0.5, 2.0)])
def test_adaptive_kl_coef(kl, expected):
    assert T.adaptive_kl_coef(1.0, kl, 0.01) == expected


def test_adaptive_kl_coef_refuses_bad_input():
    with pytest.raises(ValueError, match="kl must be a number >= 0"):
        T.adaptive_kl_coef(1.0, float("nan"), 0.01)
    with pytest.raises(ValueError, match="beta"):
        T.adaptive_kl_coef(True, 0.01, 0.01)


def test_gaussian_clip_fraction_against_sampling():
    g = torch.Generator().manual_seed(0)
    a = torch.randn(400_000, generator=g, dtype=F64)  # old policy N(0, 1)
    for delta, eps in [(0.1, 0.2), (0.3, 0.2), (0.2, 0.1)]:
        log_w = delta * a - delta ** 2 / 2  # new policy N(δ, 1)
        inside = ((log_w.exp() - 1).abs() > eps).double()
        se = inside.std().item() / math.sqrt(len(a))
        kl = delta ** 2 / 2
        assert abs(inside.mean().item() - T.gaussian_clip_fraction(kl, eps)) < 4.5 * se


def test_gaussian_clip_fraction_edges():
    assert T.gaussian_clip_fraction(0.0, 0.2) == 0.0
    assert T.gaussian_clip_fraction(0.01, 0.2) < T.gaussian_clip_fraction(0.02, 0.2)
    assert T.gaussian_clip_fraction(0.01, 0.2) < T.gaussian_clip_fraction(0.01, 0.1)
    assert 0 < T.gaussian_clip_fraction(0.5, 1.5) < 1  # ε ≥ 1: only the upper tail exists
    with pytest.raises(ValueError, match="kl >= 0"):
        T.gaussian_clip_fraction(-0.1, 0.2)
