"""Policy-gradient baselines in one state (chapter 2): scores, exact moments, the optimal baseline."""

import pytest
import torch

from acbook.baselines import (
    estimator_moments,
    estimator_variance,
    optimal_baseline,
    score_matrix,
    softmax_scores,
)

f64 = dict(dtype=torch.float64)
LOGITS = torch.tensor([0.3, -1.2, 0.8, 0.0], **f64)
Q = torch.tensor([8.5, 4.0, 5.5, -1.0], **f64)


def test_softmax_scores_closed_form():
    # ∂ log softmax(z)_a / ∂ z_k = 1[a = k] - π_k
    probs, scores = softmax_scores(LOGITS)
    pi = torch.exp(LOGITS) / torch.exp(LOGITS).sum()
    assert torch.allclose(probs, pi)
    assert torch.allclose(scores, torch.eye(4, **f64) - pi, atol=1e-15)


def test_score_matrix_of_another_policy():
    # a two-action policy π(0) = sigmoid(θ0 θ1): ∂ log σ(x)/∂x = 1 - σ(x), ∂ log(1 - σ(x))/∂x = -σ(x)
    theta = torch.tensor([0.5, 2.0], **f64)
    x = theta.prod()

    def log_probs(t):
        s = torch.sigmoid(t.prod())
        return torch.stack([s.log(), (1 - s).log()])

    s = torch.sigmoid(x)
    chain = torch.stack([theta[1], theta[0]])  # ∂x/∂θ
    expected = torch.stack([(1 - s) * chain, -s * chain])
    assert torch.allclose(score_matrix(log_probs, theta), expected)


def test_expected_score_is_zero():
    probs, scores = softmax_scores(LOGITS)
    assert (probs @ scores).abs().max() < 1e-15


def test_moments_match_a_plain_loop():
    probs, scores = softmax_scores(LOGITS)
    b = 2.5
    mean = torch.zeros(4, **f64)
    second = torch.zeros(4, **f64)
    for a in range(4):
        g = scores[a] * (Q[a] - b)
        mean += probs[a] * g
        second += probs[a] * g * g
    m, v = estimator_moments(probs, scores, Q, b)
    assert torch.allclose(m, mean) and torch.allclose(v, second - mean * mean)
    assert estimator_variance(probs, scores, Q, b).item() == pytest.approx((second - mean * mean).sum().item())


def test_baseline_does_not_move_the_mean():
    probs, scores = softmax_scores(LOGITS)
    m0, _ = estimator_moments(probs, scores, Q, 0.0)
    for b in (-7.0, 3.0, torch.tensor([1.0, 2.0, 3.0, 4.0], **f64)):
        assert torch.allclose(estimator_moments(probs, scores, Q, b)[0], m0, atol=1e-12)


def test_optimal_baseline_minimizes_variance():
    probs, scores = softmax_scores(LOGITS)
    b = optimal_baseline(probs, scores, Q)
    w = scores.pow(2).sum(-1)
    assert b.item() == pytest.approx(((probs * w * Q).sum() / (probs * w).sum()).item())
    v = estimator_variance(probs, scores, Q, b)
    for d in (-1e-3, 1e-3, -1.0, 1.0):
        assert estimator_variance(probs, scores, Q, b + d) > v
    V = probs @ Q
    assert v <= estimator_variance(probs, scores, Q, V) <= estimator_variance(probs, scores, Q, 0.0)


def test_per_component_optimal_baseline():
    probs, scores = softmax_scores(LOGITS)
    bk = optimal_baseline(probs, scores, Q, per_component=True)
    assert bk.shape == (4,)
    for k in range(4):
        w = scores[:, k] ** 2
        assert bk[k].item() == pytest.approx(((probs * w * Q).sum() / (probs * w).sum()).item())
    _, vk = estimator_moments(probs, scores, Q, bk)
    for d in (-0.1, 0.1):
        assert (estimator_moments(probs, scores, Q, bk + d)[1] > vk).all()


def test_uniform_softmax_optimal_baseline_is_the_mean_q():
    # uniform π: ‖g(a)‖² = 1 - 1/A is the same for every action, so b* = E[Q] = V exactly
    probs, scores = softmax_scores(torch.zeros(3, **f64))
    q = torch.tensor([8.5, 4.0, 5.5], **f64)
    assert optimal_baseline(probs, scores, q).item() == pytest.approx(6.0, abs=1e-12)
    # per component, by hand: b*_k = (4 Q_k + Σ_{a≠k} Q_a) / 6 = Q_k / 2 + 3
    assert optimal_baseline(probs, scores, q, per_component=True).tolist() == pytest.approx([7.25, 5.0, 5.75])


def test_errors():
    probs, scores = softmax_scores(LOGITS)
    with pytest.raises(ValueError, match=r"q must have shape \[A\] = \[4\]"):
        estimator_moments(probs, scores, Q[:3])
    with pytest.raises(ValueError, match=r"scores must have shape \[A, P\] = \[4, P\]"):
        optimal_baseline(probs, scores[:3], Q)
    with pytest.raises(ValueError, match="probs must be a distribution"):
        optimal_baseline(probs * 2, scores, Q)
    with pytest.raises(ValueError, match=r"b must be a number or have shape \[P\] = \[4\]"):
        estimator_moments(probs, scores, Q, torch.zeros(3))
    with pytest.raises(ValueError, match=r"E\[g²\] = 0"):
        optimal_baseline(torch.tensor([1.0, 0.0]), torch.zeros(2, 2), torch.tensor([1.0, 2.0]))
