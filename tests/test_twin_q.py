"""Tests for acbook.nets.TwinQ (batched critics equal separate MLPs) and polyak_update."""

import copy

import pytest
import torch
from torch import nn

from acbook.nets import Polyak, TwinQ, mlp, polyak_update


def separate_critics(twin: TwinQ) -> list[nn.Sequential]:
    """Two ordinary Linear-ReLU stacks holding the twin's weights, one per critic."""
    critics = []
    for k in range(2):
        dims = [w.shape[1] for w in twin.weights]
        net = mlp(dims[0], dims[1:], 1, activation="relu", init="default")
        linears = [m for m in net if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for lin, w, b in zip(linears, twin.weights, twin.biases):
                lin.weight.copy_(w[k].T)
                lin.bias.copy_(b[k, 0])
        critics.append(net)
    return critics


@pytest.mark.parametrize("hidden", [(256, 256), (32,), ()])
def test_batched_critics_equal_separate_mlps(hidden):
    torch.manual_seed(0)
    twin = TwinQ(11, 3, hidden)
    obs, act = torch.randn(64, 11), torch.randn(64, 3)
    q = twin(obs, act)
    assert q.shape == (2, 64)
    for k, net in enumerate(separate_critics(twin)):
        assert torch.allclose(q[k], net(torch.cat([obs, act], -1)).squeeze(-1), atol=1e-5)
    assert not torch.allclose(q[0], q[1])  # independently initialized


def test_gradients_equal_separate_mlps():
    torch.manual_seed(1)
    twin = TwinQ(5, 2, (16, 16))
    obs, act, y = torch.randn(32, 5), torch.randn(32, 2), torch.randn(32)
    nets = separate_critics(twin)
    ((twin(obs, act) - y) ** 2).sum().backward()
    for k, net in enumerate(nets):
        ((net(torch.cat([obs, act], -1)).squeeze(-1) - y) ** 2).sum().backward()
        linears = [m for m in net if isinstance(m, nn.Linear)]
        for lin, w, b in zip(linears, twin.weights, twin.biases):
            assert torch.allclose(w.grad[k], lin.weight.grad.T, atol=1e-4)
            assert torch.allclose(b.grad[k, 0], lin.bias.grad, atol=1e-4)


def test_bfloat16_hidden_matmuls_stay_near_the_float32_critics():
    torch.manual_seed(4)
    twin = TwinQ(11, 3, (256, 256), hidden_dtype=torch.bfloat16)
    obs, act, y = torch.randn(128, 11), torch.randn(128, 3), torch.randn(128)
    q = twin(obs, act)
    ((q - y) ** 2).sum().backward()
    assert q.dtype == torch.float32 and all(w.grad.dtype == torch.float32 for w in twin.weights)
    nets = separate_critics(twin)  # float32 Linear stacks with the same weights
    for k, net in enumerate(nets):
        ref = net(torch.cat([obs, act], -1)).squeeze(-1)
        ((ref - y) ** 2).sum().backward()
        err = (q[k] - ref).detach().abs().max() / ref.detach().abs().max()
        assert 0 < err < 2e-2  # rounded to bfloat16 (8-bit mantissa: 2^-8 = 0.4 % per rounding)
        g, g_ref = twin.weights[0].grad[k], nets[k][0].weight.grad.T
        assert (g - g_ref).norm() / g_ref.norm() < 0.1  # a sum over the batch: errors add up (6 % here)


def test_hidden_dtype_must_be_float32_or_bfloat16():
    with pytest.raises(ValueError, match="hidden_dtype: expected torch.float32 or torch.bfloat16"):
        TwinQ(4, 2, (8,), hidden_dtype=torch.float16)


def test_init_range_is_nn_linear_default():
    torch.manual_seed(2)
    twin = TwinQ(100, 0, (64,))
    assert twin.weights[0].abs().max() <= 0.1 and twin.weights[0].abs().max() > 0.09  # ±1/sqrt(100)
    assert twin.weights[1].abs().max() <= 1 / 8


def test_shape_errors():
    twin = TwinQ(4, 2, (8,))
    with pytest.raises(ValueError, match=r"obs \[B, 4\] and actions \[B, 2\]"):
        twin(torch.zeros(3, 4), torch.zeros(3, 1))


def test_polyak_update_against_the_formula():
    torch.manual_seed(3)
    source = nn.Sequential(nn.Linear(3, 4), nn.BatchNorm1d(4))
    target = copy.deepcopy(source)
    with torch.no_grad():
        for p in source.parameters():
            p.add_(torch.randn_like(p))
        source[1].running_mean.add_(1.0)
    t0 = {k: v.clone() for k, v in target.state_dict().items()}
    s = source.state_dict()
    tau = 0.005
    for step in range(1, 4):
        polyak_update(target, source, tau)
        for k, v in target.state_dict().items():
            if v.is_floating_point():  # phi'_k = phi + (1 - tau)^k (phi'_0 - phi)
                assert torch.allclose(v, s[k] + (1 - tau) ** step * (t0[k] - s[k]), atol=1e-6), k
    assert target[1].num_batches_tracked == t0["1.num_batches_tracked"]  # integer buffers untouched
    polyak_update(target, source, 1.0)
    assert all(torch.equal(p, q) for p, q in zip(target.parameters(), source.parameters()))


def test_polyak_update_refuses_bad_input():
    a, b = nn.Linear(2, 2), nn.Linear(2, 3)
    for tau in (0.0, 1.5, -0.1, True):
        with pytest.raises(ValueError, match=r"tau must be a number in \(0, 1\]"):
            polyak_update(a, copy.deepcopy(a), tau)
    with pytest.raises(ValueError, match=r"weight has shape \[2, 2\] in target but \[3, 2\]"):
        polyak_update(a, b, 0.5)
    with pytest.raises(ValueError, match="differ"):
        polyak_update(a, nn.Sequential(nn.Linear(2, 2)), 0.5)


def test_a_polyak_built_once_steps_as_polyak_update_does_and_survives_load_state_dict():
    torch.manual_seed(5)
    source = TwinQ(4, 2, (8,))
    target_a, target_b = copy.deepcopy(source), copy.deepcopy(source)
    with pytest.raises(ValueError, match=r"weights.0 has shape \[2, 6, 8\] in target but \[2, 6, 16\]"):
        Polyak(target_a, TwinQ(4, 2, (16,)))   # checked once, when built
    polyak = Polyak(target_b, source)
    for step in range(3):
        with torch.no_grad():
            for p in source.parameters():
                p.add_(torch.randn_like(p))
        if step == 1:   # a resume copies into the same tensors: the pairs still hold
            source.load_state_dict(copy.deepcopy(source.state_dict()))
        polyak_update(target_a, source, 0.05)
        polyak.step(0.05)
        assert all(torch.equal(p, q) for p, q in zip(target_a.parameters(), target_b.parameters()))
