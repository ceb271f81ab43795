"""Networks for actor-critic learners: an MLP builder, the actor π_θ(a|s) and the critic V_φ(s);
for SAC, twin Q critics evaluated as one batched network and the Polyak update of target networks.

See chapter 8, "Shared vs. Separate Networks", and chapter 10. Orthogonal initialization uses gain √2 for hidden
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

from acbook.distributions import Categorical, DiagGaussian, TanhGaussian

__all__ = ["mlp", "ActorCriticNet", "ACTIVATIONS", "TwinQ", "Polyak", "polyak_update", "hidden_matmul_dtype"]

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
    ``hidden_dtype=torch.bfloat16`` runs the hidden layers' matmuls in bfloat16; the heads (the
    policy's mean or logits, V), the log-std and every parameter stay float32 (see
    :func:`hidden_matmul_dtype`; chapter 9).
    """

    def __init__(self, observation_space: gym.Space, action_space: gym.Space, *, hidden: Sequence[int] = (64, 64),
                 activation: str = "tanh", shared: bool = False, init: str = "orthogonal",
                 log_std_init: float = 0.0, hidden_dtype: torch.dtype = torch.float32):
        super().__init__()
        self.hidden_dtype = hidden_matmul_dtype(hidden_dtype)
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
        # (body, head) of each output, kept out of the module tree (no new state_dict keys)
        self._policy_parts = (self.backbone, self.policy_head) if shared else (self.actor[:-1], self.actor[-1])
        self._value_parts = (self.backbone, self.value_head) if shared else (self.critic[:-1], self.critic[-1])

    @classmethod
    def from_spec(cls, observation_space: gym.Space, action_space: gym.Space, network,
                  hidden_dtype: torch.dtype = torch.float32) -> "ActorCriticNet":
        """The network an :class:`acbook.configs.NetworkConfig` (a spec's ``network`` section)
        describes: hidden, activation, shared, init, log_std_init."""
        return cls(observation_space, action_space, hidden=network.hidden, activation=network.activation,
                   shared=network.shared, init=network.init, log_std_init=network.log_std_init,
                   hidden_dtype=hidden_dtype)

    def _flat(self, obs: torch.Tensor) -> torch.Tensor:
        return obs if len(self.obs_shape) == 1 else obs.flatten(start_dim=obs.dim() - len(self.obs_shape))

    def _run(self, parts, obs: torch.Tensor, dtype: torch.dtype | None) -> torch.Tensor:
        """head(body(obs)), the body's matmuls in ``dtype`` (None: ``hidden_dtype``), the head in float32."""
        body, head = parts
        dtype = self.hidden_dtype if dtype is None else dtype
        if dtype == torch.float32:
            return head(body(obs))
        with torch.autocast(obs.device.type, dtype=dtype):
            h = body(obs)
        return head(h.to(head.weight.dtype))

    def dist(self, obs: torch.Tensor, dtype: torch.dtype | None = None) -> Categorical | DiagGaussian:
        """π_θ(·|s) for a batch of observations ``[..., obs_dim]``; ``dtype`` overrides
        ``hidden_dtype`` for this call (PPO collects in float32: a batch of N gains nothing)."""
        out = self._run(self._policy_parts, self._flat(obs), dtype)
        return Categorical(out) if self.discrete else DiagGaussian(out, self.log_std)

    forward = dist  # so torch.func.functional_call(net, params, (obs,)) gives π_θ(·|s)

    def value(self, obs: torch.Tensor, dtype: torch.dtype | None = None) -> torch.Tensor:
        """V_φ(s), shape ``obs.shape[:-1]``; ``dtype`` as in :meth:`dist`."""
        return self._run(self._value_parts, self._flat(obs), dtype).squeeze(-1)

    def actor_parameters(self) -> dict[str, nn.Parameter]:
        """θ: everything :meth:`dist` depends on, by name (the backbone too when shared)."""
        return {k: p for k, p in self.named_parameters() if not k.startswith(("critic.", "value_head."))}

    def critic_parameters(self) -> dict[str, nn.Parameter]:
        """φ: everything :meth:`value` depends on, by name (the backbone too when shared)."""
        return {k: p for k, p in self.named_parameters() if k.startswith(("critic.", "value_head.", "backbone."))}


class TwinQ(nn.Module):
    """The two Q networks Q_1(s, a), Q_2(s, a) of SAC as one batched MLP. See chapter 10.

    Layer l of both critics is one weight tensor ``[2, in, out]`` and one bias ``[2, 1, out]``, so a
    forward pass is one ``torch.baddbmm`` per layer for both critics together, not two Python calls.
    Each critic is initialized as its own ``nn.Linear`` stack would be (PyTorch's default: weights
    and biases uniform in ±1/sqrt(in)), independently of the other.
    ``forward(obs [B, obs_dim], actions [B, act_dim]) -> [2, B]``: row k is Q_{k+1}.
    ``hidden_dtype=torch.bfloat16`` runs the hidden layers' matmuls in bfloat16 (parameters, the
    output layer and Q stay float32): see :func:`hidden_matmul_dtype`.
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256), *,
                 activation: str = "relu", hidden_dtype: torch.dtype = torch.float32):
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ValueError(f"network.activation: expected one of {sorted(ACTIVATIONS)}, got {activation!r}")
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.hidden_dtype = hidden_matmul_dtype(hidden_dtype)
        dims = [self.obs_dim + self.act_dim, *(int(h) for h in hidden), 1]
        self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
        for d_in, d_out in zip(dims[:-1], dims[1:]):
            bound = 1.0 / math.sqrt(d_in)  # nn.Linear's default init, drawn per critic
            self.weights.append(nn.Parameter(torch.empty(2, d_in, d_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(2, 1, d_out).uniform_(-bound, bound)))
        self.act = ACTIVATIONS[activation]()

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Q_1(s, a) and Q_2(s, a): ``[2, B]``."""
        if obs.shape[-1] != self.obs_dim or actions.shape[-1] != self.act_dim or obs.shape[:-1] != actions.shape[:-1]:
            raise ValueError(f"TwinQ: expected obs [B, {self.obs_dim}] and actions [B, {self.act_dim}], "
                             f"got {list(obs.shape)} and {list(actions.shape)}")
        last, dt = len(self.weights) - 1, self.hidden_dtype
        x = torch.cat([obs, actions], -1).to(dt).expand(2, *obs.shape[:-1], -1)  # cast once
        for l, (w, b) in enumerate(zip(self.weights, self.biases)):
            if l < last:  # [2, B, out] = b + x @ w, both critics in one call
                x = self.act(torch.baddbmm(b.to(dt), x, w.to(dt)))
            else:
                x = torch.baddbmm(b, x.to(b.dtype), w)
        return x.squeeze(-1)


def hidden_matmul_dtype(dtype: torch.dtype) -> torch.dtype:
    """The dtype SAC's networks run their hidden layers' matmuls in: float32 (default) or bfloat16.

    bfloat16 keeps float32's range with an 8-bit mantissa; on CPUs with AMX or AVX512-BF16 its
    matmuls run several times faster. Only the hidden activations are rounded to it: parameters,
    their gradients, the optimizer and the output layers (Q, the actor's mean and log-std) stay
    float32. See chapter 10.
    """
    if dtype not in (torch.float32, torch.bfloat16):
        raise ValueError(f"hidden_dtype: expected torch.float32 or torch.bfloat16, got {dtype!r}")
    return dtype


def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """φ' ← τ φ + (1 − τ) φ' for every parameter and floating buffer, in place. See chapter 10.

    ``target`` and ``source`` must have the same parameter names and shapes (a copy of one
    network, e.g. ``copy.deepcopy``). ``tau`` in (0, 1]; ``tau = 1`` copies.
    """
    if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not 0.0 < tau <= 1.0:
        raise ValueError(f"polyak_update: tau must be a number in (0, 1], got {tau!r}")
    Polyak(target, source).step(tau)


class Polyak:
    """:func:`polyak_update` of one target network, its tensors paired with the source's (and the
    two checked alike) once when built; :meth:`step` is then one fused lerp, for every step of a
    learner. The pairs stay valid while both networks keep their tensors (``load_state_dict`` copies
    into them; ``.to(device)`` does not)."""

    def __init__(self, target: nn.Module, source: nn.Module):
        t_state, s_state = dict(target.named_parameters()), dict(source.named_parameters())
        t_state.update((k, v) for k, v in target.named_buffers() if v.is_floating_point())
        s_state.update((k, v) for k, v in source.named_buffers() if v.is_floating_point())
        if t_state.keys() != s_state.keys():
            missing, extra = sorted(s_state.keys() - t_state.keys()), sorted(t_state.keys() - s_state.keys())
            raise ValueError(f"polyak_update: target and source differ: missing in target {missing}, extra {extra}")
        for k in t_state:
            if t_state[k].shape != s_state[k].shape:
                raise ValueError(f"polyak_update: {k} has shape {list(t_state[k].shape)} in target "
                                 f"but {list(s_state[k].shape)} in source")
        self.targets, self.sources = [t_state[k] for k in t_state], [s_state[k] for k in t_state]

    @torch.no_grad()
    def step(self, tau: float) -> None:
        """φ' ← φ' + τ (φ − φ'), unchecked: ``tau`` in (0, 1] (SACConfig checks it once)."""
        torch._foreach_lerp_(self.targets, self.sources, float(tau))


LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0  # the squashed actor's log-std range


class SquashedGaussianActor(nn.Module):
    """SAC's actor: an MLP from s to the mean and log-std of u, and a = tanh(u) rescaled to the
    action bounds (:class:`acbook.distributions.TanhGaussian`). See chapter 10.

    The log-std is state-dependent and squashed smoothly into [LOG_STD_MIN, LOG_STD_MAX].
    ``forward(obs [B, obs_dim]) -> TanhGaussian`` over ``[B, act_dim]``. ``hidden_dtype`` as
    :class:`TwinQ`'s: the body's matmuls in that dtype, the head and the distribution in float32.
    """

    def __init__(self, obs_dim: int, action_space: gym.spaces.Box, hidden: Sequence[int] = (256, 256), *,
                 activation: str = "relu", hidden_dtype: torch.dtype = torch.float32):
        super().__init__()
        if not isinstance(action_space, gym.spaces.Box) or len(action_space.shape) != 1:
            raise TypeError(f"SquashedGaussianActor: actions must be a 1-D Box, got {action_space}")
        self.act_dim = int(action_space.shape[0])
        self.hidden_dtype = hidden_matmul_dtype(hidden_dtype)
        self.body = mlp(int(obs_dim), hidden, activation=activation, init="default")
        self.head = nn.Linear(int(list(hidden)[-1]) if hidden else int(obs_dim), 2 * self.act_dim)
        if not np.all(action_space.high > action_space.low):
            raise ValueError(f"SquashedGaussianActor: every bound needs high > low, got {action_space}")
        self.register_buffer("low", torch.as_tensor(action_space.low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(action_space.high, dtype=torch.float32))

    def forward(self, obs: torch.Tensor) -> TanhGaussian:
        low_precision = self.hidden_dtype != torch.float32
        with torch.autocast(obs.device.type, dtype=self.hidden_dtype, enabled=low_precision):
            h = self.body(obs)
        mean, raw = self.head(h.to(self.head.weight.dtype)).chunk(2, dim=-1)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(raw) + 1.0)
        return TanhGaussian(mean, log_std, self.low, self.high, check=False)  # bounds checked above, once
