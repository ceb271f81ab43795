"""acbook.nets and acbook.distributions: shapes, initialization, parameter split, and the
distributions' formulas against torch.distributions (an independent implementation)."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch.distributions import Categorical as TorchCategorical
from torch.distributions import Normal, kl_divergence

from acbook.distributions import Categorical, DiagGaussian
from acbook.nets import ActorCriticNet, mlp

OBS = gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)
DISCRETE = gym.spaces.Discrete(3)
BOX = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)


@pytest.mark.parametrize("shared", [False, True])
@pytest.mark.parametrize("action_space", [DISCRETE, BOX], ids=["discrete", "box"])
def test_shapes(shared, action_space):
    net = ActorCriticNet(OBS, action_space, hidden=[16, 16], shared=shared, log_std_init=-0.5)
    obs = torch.randn(5, 7, 4)  # [T, N, obs]
    d = net.dist(obs)
    a = d.sample()
    assert a.shape == ((5, 7) if action_space is DISCRETE else (5, 7, 2))
    assert d.log_prob(a).shape == (5, 7) and d.entropy().shape == (5, 7)
    assert net.value(obs).shape == (5, 7)
    if action_space is BOX:
        assert torch.allclose(net.log_std, torch.full((2,), -0.5))


def test_parameter_split():
    sep = ActorCriticNet(OBS, DISCRETE, hidden=[8])
    a, c = sep.actor_parameters(), sep.critic_parameters()
    assert set(a).isdisjoint(c) and set(a) | set(c) == {k for k, _ in sep.named_parameters()}
    shared = ActorCriticNet(OBS, BOX, hidden=[8], shared=True)
    a, c = shared.actor_parameters(), shared.critic_parameters()
    assert {k for k in a if k in c} == {"backbone.0.weight", "backbone.0.bias"}
    assert "log_std" in a and "log_std" not in c and "value_head.weight" in c


def test_orthogonal_init_gains():
    net = ActorCriticNet(OBS, DISCRETE, hidden=[64, 64])
    w_hidden, w_pi, w_v = net.actor[0].weight, net.actor[-1].weight, net.critic[-1].weight
    # orthogonal with gain g and out <= in: W Wᵀ = g² I
    assert torch.allclose(w_pi @ w_pi.T, 0.01**2 * torch.eye(3), atol=1e-7)
    assert torch.allclose(w_v @ w_v.T, torch.eye(1), atol=1e-5)
    assert torch.allclose(w_hidden.T @ w_hidden, 2 * torch.eye(4), atol=1e-5)  # out 64 > in 4: columns
    assert torch.all(net.actor[0].bias == 0)
    default = mlp(4, [64], 2, init="default")
    assert not torch.all(default[0].bias == 0)


def test_near_uniform_first_policy():
    net = ActorCriticNet(OBS, DISCRETE, hidden=[64, 64])
    ent = net.dist(torch.randn(100, 4)).entropy()
    assert torch.all(ent > math.log(3) - 1e-3)


def test_bad_config_names_the_field():
    with pytest.raises(ValueError, match="network.activation"):
        mlp(4, [8], 2, activation="gelu")
    with pytest.raises(ValueError, match="network.init"):
        mlp(4, [8], 2, init="xavier")
    with pytest.raises(TypeError, match="actions must be Discrete or a 1-D Box"):
        ActorCriticNet(OBS, gym.spaces.MultiBinary(3))


def test_categorical_matches_torch():
    logits = torch.randn(6, 4)
    ours, ref = Categorical(logits), TorchCategorical(logits=logits)
    a = torch.tensor([0, 1, 2, 3, 0, 1])
    assert torch.allclose(ours.log_prob(a), ref.log_prob(a), atol=1e-6)
    assert torch.allclose(ours.entropy(), ref.entropy(), atol=1e-6)
    other = torch.randn(6, 4)
    assert torch.allclose(ours.kl(Categorical(other)), kl_divergence(ref, TorchCategorical(logits=other)), atol=1e-6)
    assert torch.equal(ours.mode(), logits.argmax(-1))


def test_diag_gaussian_matches_torch():
    mean, log_std = torch.randn(5, 3), torch.randn(3)
    ours, ref = DiagGaussian(mean, log_std), Normal(mean, log_std.exp())
    a = torch.randn(5, 3) * 3
    assert torch.allclose(ours.log_prob(a), ref.log_prob(a).sum(-1), atol=1e-5)
    assert torch.allclose(ours.entropy(), ref.entropy().sum(-1), atol=1e-5)
    m2, s2 = torch.randn(5, 3), torch.randn(3)
    assert torch.allclose(ours.kl(DiagGaussian(m2, s2)), kl_divergence(ref, Normal(m2, s2.exp())).sum(-1), atol=1e-5)
    g1, g2 = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    assert torch.equal(ours.sample(g1), ours.sample(g2))


def test_categorical_sampling_frequencies():
    probs = torch.tensor([0.2, 0.5, 0.3])
    d = Categorical(probs.log().expand(20000, 3))
    freq = torch.bincount(d.sample(torch.Generator().manual_seed(0)), minlength=3).float() / 20000
    assert torch.allclose(freq, probs, atol=0.015)


@pytest.mark.parametrize("shared", [False, True])
def test_bfloat16_hidden_layers_keep_heads_and_parameters_float32(shared):
    obs_space, act_space = gym.spaces.Box(-1, 1, (7,)), gym.spaces.Box(-1, 1, (3,))
    torch.manual_seed(0)
    f32 = ActorCriticNet(obs_space, act_space, hidden=(32, 32), shared=shared)
    bf16 = ActorCriticNet(obs_space, act_space, hidden=(32, 32), shared=shared, hidden_dtype=torch.bfloat16)
    bf16.load_state_dict(f32.state_dict())  # same keys: the body/head split adds none
    obs = torch.randn(64, 7)
    # float32: exactly the plain stack
    mean = (f32.policy_head(f32.backbone(obs)) if shared else f32.actor(obs))
    assert torch.equal(f32.dist(obs).mean, mean)
    d, v = bf16.dist(obs), bf16.value(obs)
    assert d.mean.dtype == v.dtype == torch.float32 and all(p.dtype == torch.float32 for p in bf16.parameters())
    # the hidden activations rounded to bfloat16 (8-bit mantissa): close to float32, not equal
    assert torch.allclose(d.mean, f32.dist(obs).mean, atol=2e-2) and not torch.equal(d.mean, f32.dist(obs).mean)
    assert torch.allclose(v, f32.value(obs), atol=5e-2, rtol=2e-2)
    # a per-call override runs the same net in float32
    assert torch.equal(bf16.dist(obs, dtype=torch.float32).mean, f32.dist(obs).mean)
    (d.log_prob(d.sample()).sum() + v.sum()).backward()
    assert all(p.grad is not None and p.grad.dtype == torch.float32 for p in bf16.parameters())


def test_hidden_dtype_must_be_float32_or_bfloat16():
    with pytest.raises(ValueError, match="hidden_dtype: expected torch.float32 or torch.bfloat16"):
        ActorCriticNet(gym.spaces.Box(-1, 1, (2,)), gym.spaces.Discrete(2), hidden_dtype=torch.float16)
