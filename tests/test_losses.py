"""acbook.losses: chapter 8's walkthrough, masks, reductions, bad input.

Expected numbers come from the lecture (the 3-state walkthrough) or from plain loops here.
"""

import pytest
import torch

from acbook.losses import explained_variance, masked_mean, policy_gradient_loss, value_loss
from acbook.returns import nstep_targets, td_errors, td_targets

# Lecture, chapter 8 walkthrough: A -right-> B -right-> C, rewards 1 and 3, γ = 0.9,
# V̂(A) = 2, V̂(B) = 5, V̂(C) = 8 (C is where the batch ends: its value is the bootstrap).
REWARDS = torch.tensor([1.0, 3.0], dtype=torch.float64)
VALUES = torch.tensor([2.0, 5.0, 8.0], dtype=torch.float64)
GAMMA = 0.9


def test_walkthrough_targets_loss_advantages():
    y = td_targets(REWARDS, VALUES, gamma=GAMMA)
    assert torch.allclose(y, torch.tensor([5.5, 10.2], dtype=torch.float64))
    assert torch.allclose(nstep_targets(REWARDS, VALUES, gamma=GAMMA, n=1), y)
    # the lecture's critic loss is the plain sum of squares: 12.25 + 27.04 = 39.29
    loss = value_loss(VALUES[:-1], y, reduction="sum")
    assert loss.item() == pytest.approx(39.29, abs=1e-12)
    assert value_loss(VALUES[:-1], y).item() == pytest.approx(39.29 / 2, abs=1e-12)
    adv = td_errors(REWARDS, VALUES, gamma=GAMMA)
    assert torch.allclose(adv, torch.tensor([3.5, 5.2], dtype=torch.float64))


def test_walkthrough_critic_gradient_pushes_values_to_targets():
    v = VALUES[:-1].clone().requires_grad_(True)
    value_loss(v, td_targets(REWARDS, VALUES, gamma=GAMMA), reduction="sum").backward()
    # d/dV (V - y)^2 = 2 (V - y) = 2 (2 - 5.5), 2 (5 - 10.2): descent raises both values
    assert torch.allclose(v.grad, torch.tensor([-7.0, -10.4], dtype=torch.float64))


def test_walkthrough_positive_advantages_raise_prob_of_right():
    logits = torch.zeros(2, 2, requires_grad=True)  # states A, B; actions left=0, right=1
    right = torch.tensor([1, 1])
    adv = td_errors(REWARDS, VALUES, gamma=GAMMA).float()
    log_prob = torch.log_softmax(logits, -1).gather(1, right[:, None]).squeeze(1)
    policy_gradient_loss(log_prob, adv).backward()
    with torch.no_grad():
        new = torch.softmax(logits - 0.1 * logits.grad, -1)
    assert torch.all(new[:, 1] > 0.5)


def test_policy_gradient_loss_matches_loop_and_detaches_advantages():
    log_prob = torch.tensor([-0.5, -1.0, -2.0], requires_grad=True)
    adv = torch.tensor([1.0, -2.0, 3.0], requires_grad=True)
    mask = torch.tensor([True, False, True])
    loss = policy_gradient_loss(log_prob, adv, mask)
    expected = -((-0.5 * 1.0) + (-2.0 * 3.0)) / 2
    assert loss.item() == pytest.approx(expected)
    loss.backward()
    assert adv.grad is None or torch.all(adv.grad == 0)
    assert torch.allclose(log_prob.grad, torch.tensor([-0.5, 0.0, -1.5]))
    assert policy_gradient_loss(log_prob, adv, mask, reduction="sum").item() == pytest.approx(expected * 2)


def test_masked_entries_do_not_count():
    v = torch.tensor([[1.0, 2.0], [3.0, 4.0]])
    y = torch.tensor([[1.5, 2.0], [1e6, 5.0]])
    mask = torch.tensor([[True, True], [False, True]])
    assert value_loss(v, y, mask).item() == pytest.approx((0.25 + 0 + 1) / 3)
    y2 = y.clone()
    y2[1, 0] = -7.0
    assert value_loss(v, y2, mask).item() == value_loss(v, y, mask).item()
    assert masked_mean(v, mask).item() == pytest.approx((1 + 2 + 4) / 3)


def test_explained_variance():
    y = torch.tensor([1.0, 2.0, 3.0, 4.0])
    assert explained_variance(y, y).item() == pytest.approx(1.0)
    assert explained_variance(torch.full_like(y, 2.5), y).item() == pytest.approx(0.0)
    assert torch.isnan(explained_variance(y, torch.ones(4)))
    mask = torch.tensor([True, True, True, False])
    assert explained_variance(torch.tensor([1.0, 2.0, 3.0, 99.0]), y, mask).item() == pytest.approx(1.0)


def test_bad_input_names_the_problem():
    with pytest.raises(ValueError, match="targets must have the shape of values"):
        value_loss(torch.zeros(3), torch.zeros(4))
    with pytest.raises(ValueError, match="advantages must have the shape of log_prob"):
        policy_gradient_loss(torch.zeros(3), torch.zeros(3, 1))
    with pytest.raises(ValueError, match="mask"):
        value_loss(torch.zeros(3), torch.zeros(3), torch.ones(2, dtype=torch.bool))
    with pytest.raises(ValueError, match="reduction"):
        value_loss(torch.zeros(3), torch.zeros(3), reduction="avg")
