"""acbook.returns.discounted_cumsum, the backward loop of mc_targets and gae: its two paths
(NumPy views without gradients, tensors with them) against a plain Python loop and each other."""

import numpy as np
import pytest
import torch

from acbook.returns import discounted_cumsum, gae, mc_targets


def reference(x, c):
    """y_t = x_t + c_t y_{t+1}, one number at a time, in float64."""
    x, c = np.asarray(x, np.float64), np.asarray(c, np.float64)
    y, nxt = np.zeros_like(x), np.zeros(x.shape[1:])
    for t in reversed(range(len(x))):
        nxt = x[t] + c[t] * nxt
        y[t] = nxt
    return y


@pytest.mark.parametrize("shape", [(0,), (1,), (7,), (0, 3), (9, 4)])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_both_paths_match_a_plain_loop_and_each_other(shape, dtype):
    g = torch.Generator().manual_seed(0)
    x = torch.randn(shape, generator=g, dtype=dtype)
    c = torch.rand(shape, generator=g, dtype=dtype) * (torch.rand(shape, generator=g) > 0.2)
    fast = discounted_cumsum(x, c)  # no gradient: the NumPy path
    slow = discounted_cumsum(x.clone().requires_grad_(), c)  # the tensor path
    assert fast.dtype == slow.dtype == dtype and fast.shape == slow.shape == x.shape
    assert torch.equal(fast, slow.detach())  # the same float operations in the same order
    np.testing.assert_allclose(fast.numpy(), reference(x, c), rtol=1e-5, atol=1e-6)


def test_the_numpy_path_leaves_its_inputs_alone_and_returns_a_fresh_tensor():
    x, c = torch.ones(4, 2), torch.full((4, 2), 0.5)
    x0, c0 = x.clone(), c.clone()
    y = discounted_cumsum(x, c)
    assert torch.equal(x, x0) and torch.equal(c, c0)
    assert y.data_ptr() not in (x.data_ptr(), c.data_ptr())
    assert torch.allclose(y[:, 0], torch.tensor([1.875, 1.75, 1.5, 1.0]))


def test_non_contiguous_inputs():
    x = torch.arange(24.0).reshape(4, 6)[:, ::2]  # a strided view
    c = torch.full((6, 4), 0.9).T[:, :3]
    np.testing.assert_allclose(discounted_cumsum(x, c).numpy(), reference(x, c), rtol=1e-6)


def test_gradients_match_with_and_without_grad_mode():
    values = torch.linspace(0, 1, 6, requires_grad=True)
    rewards, term = torch.ones(5), torch.tensor([0, 1, 0, 0, 0])
    adv, _ = gae(rewards, values, terminated=term)
    (grad,) = torch.autograd.grad(adv.sum(), values)
    assert grad.abs().sum() > 0
    with torch.no_grad():
        adv_ng, _ = gae(rewards, values, terminated=term)
    assert not adv_ng.requires_grad and torch.equal(adv.detach(), adv_ng)
    assert torch.equal(gae(rewards, values.detach(), terminated=term)[0], adv_ng)


def test_mc_targets_with_rewards_that_require_grad():
    r = torch.tensor([1.0, 2.0, 3.0], requires_grad=True)
    g = mc_targets(r, gamma=0.5, dones=[0, 1, 0])
    assert torch.allclose(g.detach(), torch.tensor([2.0, 2.0, 3.0]))
    (grad,) = torch.autograd.grad(g.sum(), r)
    assert torch.allclose(grad, torch.tensor([1.0, 1.5, 1.0]))  # r_0 once; r_1 in G_0 (x0.5) and G_1
