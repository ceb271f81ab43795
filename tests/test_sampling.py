"""Tests for acbook.sampling: shapes, seeds and the sampled moments.

Moment checks use fixed seeds and tolerances of 5 standard errors.
"""

import math

import pytest
import torch

from acbook.sampling import noisy_rewards, sampled_returns


def test_noisy_rewards_shape_seed_and_moments():
    r = noisy_rewards([0.0, 2.0, -1.0], 3.0, 20000, seed=0)
    assert r.shape == (3, 20000) and r.dtype == torch.float64
    assert torch.equal(r, noisy_rewards([0.0, 2.0, -1.0], 3.0, 20000, seed=0))
    assert not torch.equal(r, noisy_rewards([0.0, 2.0, -1.0], 3.0, 20000, seed=1))
    se_mean = 3.0 / math.sqrt(20000)
    assert r.mean(1).tolist() == pytest.approx([0.0, 2.0, -1.0], abs=5 * se_mean)
    se_var = 9.0 * math.sqrt(2 / 19999)
    assert r.var(1).tolist() == pytest.approx([9.0] * 3, abs=5 * se_var)
    assert torch.equal(noisy_rewards([1.0, 2.0], 0.0, 4, seed=3), torch.tensor([[1.0] * 4, [2.0] * 4], dtype=torch.float64))


def test_sampled_returns_moments_and_chunks():
    gamma, sigma, T, n = 0.9, 2.0, 30, 20000
    g = sampled_returns([1.0] * T, sigma, n, gamma=gamma, seed=0, chunk=3000)
    assert g.shape == (n,)
    mean = sum(gamma**k for k in range(T))
    var = sigma**2 * sum(gamma ** (2 * k) for k in range(T))
    assert g.mean().item() == pytest.approx(mean, abs=5 * math.sqrt(var / n))
    assert g.var().item() == pytest.approx(var, abs=5 * var * math.sqrt(2 / (n - 1)))
    # one chunk holding everything gives the same draws as noisy_rewards with the same seed
    r = noisy_rewards([1.0] * T, sigma, 50, seed=4)
    direct = sum(gamma**k * r[k] for k in range(T))
    assert sampled_returns([1.0] * T, sigma, 50, gamma=gamma, seed=4, chunk=50) == pytest.approx(direct, abs=1e-12)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="means must be a non-empty 1-D"):
        noisy_rewards([[1.0]], 1.0, 3, seed=0)
    with pytest.raises(ValueError, match="sigma"):
        noisy_rewards([1.0], -1.0, 3, seed=0)
    with pytest.raises(ValueError, match="num"):
        sampled_returns([1.0], 1.0, 0, gamma=0.9, seed=0)
