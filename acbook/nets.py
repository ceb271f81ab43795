"""Networks for actor-critic learners: an MLP builder, the actor π_θ(a|s) and the critic V_φ(s).

See chapter 8, "Shared vs. Separate Networks". Orthogonal initialization uses gain √2 for hidden
layers, 0.01 for the policy head (a near-uniform / near-zero-mean first policy) and 1 for the value
head; ``init="default"`` keeps PyTorch's initialization.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from acbook.distributions import Categorical, DiagGaussian

__all__ = ["mlp", "ActorCriticNet", "ACTIVATIONS"]

ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}
_INITS = ("orthogonal", "default")
HIDDEN_GAIN, POLICY_GAIN, VALUE_GAIN = math.sqrt(2), 0.01, 1.0


def _linear(in_dim: int, out_dim: int, init: str, gain: float) -> nn.Linear:
    layer = nn.Linear(in_dim, out_dim)
    if init == "orthogonal":
        nn.init.orthogonal_(layer.weight, gain=gain)
        nn.init.zeros_(layer.bias)
    return layer


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int | None = None, *, activation: str = "tanh",
        init: str = "orthogonal", out_gain: float = 1.0) -> nn.Sequential:
    """Linear-activation stack ``in_dim -> hidden... [-> out_dim]``; no output layer if ``out_dim`` is None."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"network.activation: expected one of {sorted(ACTIVATIONS)}, got {activation!r}")
    if init not in _INITS:
        raise ValueError(f"network.init: expected one of {list(_INITS)}, got {init!r}")
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        layers += [_linear(d, int(h), init, HIDDEN_GAIN), ACTIVATIONS[activation]()]
        d = int(h)
    if out_dim is not None:
        layers.append(_linear(d, out_dim, init, out_gain))
    return nn.Sequential(*layers)


class ActorCriticNet(nn.Module):
    """Actor π_θ(a|s) and critic V_φ(s) for a Box observation space.

    Discrete actions: categorical over logits. Box actions: diagonal Gaussian whose mean comes from
    the network and whose ``log_std`` is a state-independent parameter (sample unclipped; clip only
    when stepping the env). ``shared=True`` puts one backbone under a policy head and a value head
    (A3C style); :meth:`actor_parameters` and :meth:`critic_parameters` then both contain the
    backbone, so each optimizer moves it (the interference chapter 8 warns about).
    """

    def __init__(self, observation_space: gym.Space, action_space: gym.Space, *, hidden: Sequence[int] = (64, 64),
                 activation: str = "tanh", shared: bool = False, init: str = "orthogonal",
                 log_std_init: float = 0.0):
        super().__init__()
        if not isinstance(observation_space, gym.spaces.Box):
            raise TypeError(f"ActorCriticNet: observations must be a Box space, got {observation_space}")
        obs_dim = int(np.prod(observation_space.shape))
        if isinstance(action_space, gym.spaces.Discrete):
            self.discrete, out_dim = True, int(action_space.n)
        elif isinstance(action_space, gym.spaces.Box) and len(action_space.shape) == 1:
            self.discrete, out_dim = False, int(action_space.shape[0])
            self.log_std = nn.Parameter(torch.full((out_dim,), float(log_std_init)))
        else:
            raise TypeError(f"ActorCriticNet: actions must be Discrete or a 1-D Box, got {action_space}")
        self.obs_shape, self.obs_dim, self.act_out, self.shared = observation_space.shape, obs_dim, out_dim, shared
        hidden = list(hidden)
        feat = hidden[-1] if hidden else obs_dim
        kw = dict(activation=activation, init=init)
        if shared:
            self.backbone = mlp(obs_dim, hidden, **kw)
            self.policy_head = _linear(feat, out_dim, init, POLICY_GAIN)
            self.value_head = _linear(feat, 1, init, VALUE_GAIN)
        else:
            self.actor = mlp(obs_dim, hidden, out_dim, out_gain=POLICY_GAIN, **kw)
            self.critic = mlp(obs_dim, hidden, 1, out_gain=VALUE_GAIN, **kw)

    def _flat(self, obs: torch.Tensor) -> torch.Tensor:
        return obs if len(self.obs_shape) == 1 else obs.flatten(start_dim=obs.dim() - len(self.obs_shape))

    def dist(self, obs: torch.Tensor) -> Categorical | DiagGaussian:
        """π_θ(·|s) for a batch of observations ``[..., obs_dim]``."""
        obs = self._flat(obs)
        out = self.policy_head(self.backbone(obs)) if self.shared else self.actor(obs)
        return Categorical(out) if self.discrete else DiagGaussian(out, self.log_std)

    forward = dist  # so torch.func.functional_call(net, params, (obs,)) gives π_θ(·|s)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V_φ(s), shape ``obs.shape[:-1]``."""
        obs = self._flat(obs)
        out = self.value_head(self.backbone(obs)) if self.shared else self.critic(obs)
        return out.squeeze(-1)

    def actor_parameters(self) -> dict[str, nn.Parameter]:
        """θ: everything :meth:`dist` depends on, by name (the backbone too when shared)."""
        return {k: p for k, p in self.named_parameters() if not k.startswith(("critic.", "value_head."))}

    def critic_parameters(self) -> dict[str, nn.Parameter]:
        """φ: everything :meth:`value` depends on, by name (the backbone too when shared)."""
        return {k: p for k, p in self.named_parameters() if k.startswith(("critic.", "value_head.", "backbone."))}
