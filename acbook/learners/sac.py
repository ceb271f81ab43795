"""Soft actor-critic (chapter 10): off-policy, from a replay buffer, with twin Q critics.

One :meth:`SAC.update` is one step of every env and its share of gradient steps:

1. act: uniformly random actions before ``learning_starts`` env steps, then a ~ π(·|s) from the
   tanh-squashed Gaussian actor; store the step in the replay buffer (the autoreset step is
   never stored as a transition; truncation and termination are kept apart);
2. ``utd × num_envs`` gradient steps (``utd`` gradient steps per env step), each on a uniform
   minibatch: the twin critics regress on y = r + γ(1 − terminated)(min Q'(s', a') − α log π(a'|s'))
   with a' from the current actor and Q' the Polyak-averaged target critics; the actor minimizes
   E[α log π(a|s) − min Q(s, a)] through the reparameterized a; with ``alpha: auto`` the
   temperature follows the entropy target; the targets move by τ. With ``twin: false`` the target
   and the actor use the first critic alone (the second is still fitted, never used): the
   single-critic ablation of chapter 10. ``hidden_dtype: bfloat16`` runs the hidden layers'
   matmuls of all three networks in bfloat16 (parameters, output layers and losses stay float32).

Metrics of ``update`` (means over its gradient steps; absent before learning starts):
``critic_loss`` (sum of the two critics' MSE), ``actor_loss``, ``q`` (mean min-Q of the actor's
actions), ``entropy`` (−mean log π), ``alpha``, and ``buffer`` (valid transitions stored).

With ``probe_every: N`` (0: off) the learner also measures its critics' bias every N env steps
once learning has started (:func:`q_probe`): one row of ``probes.csv`` per probe, through the
runner's extra-log hook (``LOGS``, :meth:`SAC.pop_logs`). The probe has its own envs and
generator, so the training run is the same with it or without it.
"""

from __future__ import annotations

import copy

import torch

from acbook import envs as _envs
from acbook.buffers import ReplayBuffer
from acbook.learners.base import LearnerBase
from acbook.learners.configs import SACConfig
from acbook.learners.optim import clipped_step
from acbook.learners.rng import derived_seed, generator, seeded
from acbook.nets import Polyak, SquashedGaussianActor, TwinQ
from acbook.returns import soft_td_target

__all__ = ["SAC", "SACConfig", "q_probe"]

PROBE_STATES = 24    # fixed start states of each critic probe (q_probe)
PROBE_HORIZON = 600  # steps of each probe rollout (γ^600 ≈ 0.0024 at γ = 0.99)


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam with its fused kernel (one pass over every parameter per step instead of one per
    operation); the same update as the default implementation up to float rounding."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def mean_metrics(steps: list[dict[str, torch.Tensor]]) -> dict[str, float]:
    """The mean of each metric over gradient steps, read off as floats once (not once per step)."""
    if not steps:
        return {}
    means = torch.stack([torch.stack(list(m.values())) for m in steps]).mean(0).tolist()
    return dict(zip(steps[0], means))


class Temperature:
    """SAC's entropy temperature α: a fixed number, or (``alpha: auto``) learned by gradient steps
    on −log α · (log π + target_entropy), which raise α while the entropy is below the target."""

    def __init__(self, alpha, target_entropy, act_dim: int, lr: float, device):
        learned = alpha == "auto"
        self.target_entropy = -float(act_dim) if target_entropy is None else float(target_entropy)
        self.log_alpha = torch.tensor(1.0 if learned else float(alpha), device=device).log()
        self.opt = adam([self.log_alpha.requires_grad_()], lr) if learned else None

    @property
    def alpha(self) -> torch.Tensor:
        return self.log_alpha.detach().exp()

    def step(self, logp: torch.Tensor) -> None:
        if self.opt is not None:
            loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
            clipped_step(self.opt, [self.log_alpha], loss, None, measure=False)

    def state_dict(self) -> dict:
        return {"log_alpha": self.log_alpha.detach(), "opt": self.opt.state_dict() if self.opt else None}

    def load_state_dict(self, d: dict) -> None:
        with torch.no_grad():
            self.log_alpha.copy_(d["log_alpha"])
        if self.opt is not None:
            self.opt.load_state_dict(d["opt"])


@torch.no_grad()
def q_probe(sac: "SAC") -> dict[str, float]:
    """The critics against Monte Carlo soft returns, at a fixed batch of states. See chapter 10.

    ``PROBE_STATES`` fresh envs are reset with seeds that depend on nothing else (the same states
    at every probe of every run); at each state s the current actor samples a, the critics give
    Q1(s, a) and Q2(s, a), and the env plays a and then the actor, with no time limit before
    ``PROBE_HORIZON`` steps, for the discounted soft return
    G = r_0 + Σ_{k≥1} γ^k (r_k − α log π(a_k|s_k)) (an episode that terminates adds nothing after).
    Observation statistics are the training env's, frozen; rewards are raw. The actions come from a
    generator of (seed, env step), not the learner's. Returns the means over the states of Q1, Q2,
    min(Q1, Q2) and G, with the env step and α.
    """
    a, m = sac.config, PROBE_STATES
    env = _envs.make_vector_env(sac.env_config.model_copy(update={"max_episode_steps": PROBE_HORIZON}), 0,
                                num_envs=m, vectorization="sync", normalize_reward=False)
    _envs.copy_obs_normalization(sac.loop.env, env, freeze=True)
    gen = generator(derived_seed(sac.seed, 2, sac.env_steps), sac.device)
    alpha = float(sac.temperature.alpha)
    o, _ = env.reset(seed=10_000)  # sub-env i: seed 10 000 + i
    obs = torch.as_tensor(o, dtype=torch.float32, device=sac.device)
    act = sac.actor(obs).sample(gen)
    q = sac.critic(obs, act)  # [2, M]
    G, alive = torch.zeros(m, dtype=torch.float64), torch.ones(m, dtype=torch.bool)
    for k in range(PROBE_HORIZON):
        o, r, te, tr, _ = env.step(sac.loop.env_action(act))
        G += alive * a.gamma ** k * torch.as_tensor(r, dtype=torch.float64)
        alive &= ~torch.as_tensor(te | tr)
        if not alive.any():
            break
        act, logp = sac.actor(torch.as_tensor(o, dtype=torch.float32, device=sac.device)).rsample_and_log_prob(gen)
        G -= alive * a.gamma ** (k + 1) * alpha * logp.double().cpu()
    env.close()
    q = q.double().cpu()
    return {"env_step": sac.env_steps, "q1": q[0].mean().item(), "q2": q[1].mean().item(),
            "q_min": q.min(0).values.mean().item(), "soft_return": G.mean().item(), "alpha": alpha}


class SAC(LearnerBase):
    """Chapter 10's SAC learner (the runner's contract: :class:`acbook.learners.base.Learner`).

    ``SAC(SACConfig(...), seed, env="Pendulum-v1", network=NetworkConfig(hidden=[256, 256],
    activation="relu"))``, or ``SAC(spec, seed)``: see :class:`acbook.learners.base.LearnerBase`."""

    Config = SACConfig
    FINITE = ("critic_loss", "actor_loss")
    LOGS = ("probes",)   # the runner's extra CSVs: rows from pop_logs()

    def __init__(self, config: SACConfig, seed: int, **setup):
        super().__init__(config, seed, **setup)
        a, dev = self.config, self.device
        obs_space, space = self.loop.env.single_observation_space, self.loop.env.single_action_space
        obs_dim, act_dim, net = int(obs_space.shape[0]), int(space.shape[0]), self.network_config
        dt = getattr(torch, a.hidden_dtype)  # float32, or bfloat16 hidden matmuls
        self.actor, self.critic = seeded(self.seed, lambda: (
            SquashedGaussianActor(obs_dim, space, net.hidden, activation=net.activation, hidden_dtype=dt),
            TwinQ(obs_dim, act_dim, net.hidden, activation=net.activation, hidden_dtype=dt)))
        self.actor, self.critic = self.actor.to(dev), self.critic.to(dev)
        self.policy = self.actor
        self.target = copy.deepcopy(self.critic).requires_grad_(False)
        self.polyak = Polyak(self.target, self.critic)  # target ← τ critic + (1 − τ) target
        self.buffer = ReplayBuffer(a.buffer_size, self.loop.num_envs, obs_space.shape, (act_dim,), device=dev,
                                   checked=False)  # the loop below passes what add() expects
        self.actor_opt = adam(self.actor.parameters(), a.actor_lr)
        self.critic_opt = adam(self.critic.parameters(), a.critic_lr)
        self.temperature = Temperature(a.alpha, a.target_entropy, act_dim, a.critic_lr, dev)
        self.low = torch.as_tensor(space.low, device=dev)
        self.high = torch.as_tensor(space.high, device=dev)
        self._debt = 0.0  # gradient steps owed (utd × env steps, carried when not an integer)
        self._probes: list[dict] = []  # q_probe rows not yet popped

    def update(self) -> dict[str, float]:
        """One step of every env, stored in the buffer, then its gradient steps. See chapter 10."""
        a, obs = self.config, self.loop.obs
        if self.env_steps < a.learning_starts:
            u = torch.rand((self.loop.num_envs, self.low.numel()), generator=self.generator, device=self.device)
            actions = self.low + (self.high - self.low) * u
        else:
            with torch.no_grad():
                actions = self.actor(obs).sample(self.generator)
        s = self.loop.step(actions)
        self.buffer.add(obs, actions, s.rewards, s.obs, s.terminated, s.truncated)
        self.updates += 1
        if self.env_steps < a.learning_starts:
            return {"buffer": float(len(self.buffer))}
        self._debt += a.utd * self.loop.num_envs
        stats = []
        while self._debt >= 1.0:
            stats.append(self.gradient_step())
            self._debt -= 1.0
        n = a.probe_every
        if n and self.env_steps // n > (self.env_steps - self.loop.num_envs) // n:
            self._probes.append(q_probe(self))
        return self.checked({**mean_metrics(stats), "buffer": float(len(self.buffer))})

    def gradient_step(self) -> dict[str, torch.Tensor]:
        """One minibatch: critics, then actor, then temperature, then the targets (metrics as 0-dim tensors)."""
        a, b = self.config, self.buffer.sample(self.config.batch_size, self.generator)
        alpha = self.temperature.alpha
        with torch.no_grad():
            a_next, logp_next = self.actor(b.next_obs).rsample_and_log_prob(self.generator)
            q_next = self.target(b.next_obs, a_next)  # [2, B]; twin: false passes Q1' twice
            y = soft_td_target(b.rewards, b.terminated, q_next[0], q_next[int(a.twin)], logp_next, a.gamma, alpha)
        critic_loss = (self.critic(b.obs, b.actions) - y).pow(2).mean(-1).sum()
        clipped_step(self.critic_opt, self.critic.parameters(), critic_loss, None, measure=False)
        act, logp = self.actor(b.obs).rsample_and_log_prob(self.generator)
        self.critic.requires_grad_(False)  # the actor's loss moves the actor only
        q = self.critic(b.obs, act)[: 1 + a.twin].min(0).values  # twin: false uses the first critic only
        self.critic.requires_grad_(True)
        actor_loss = (alpha * logp - q).mean()
        clipped_step(self.actor_opt, self.actor.parameters(), actor_loss, None, measure=False)
        self.temperature.step(logp)
        self.polyak.step(a.tau)
        return {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(), "q": q.detach().mean(),
                "entropy": -logp.detach().mean(), "alpha": alpha}

    def pop_logs(self) -> dict[str, list[dict]]:
        """Rows for the runner's extra CSVs since the last call: ``{"probes": [q_probe rows]}``."""
        rows, self._probes = self._probes, []
        return {"probes": rows}

    def replay(self, actions: torch.Tensor | None) -> None:
        """Step the fresh env with the actions a run took ([T, num_envs, act_dim]) and store each
        step: the buffer and the env as that run left them (a handoff, `acbook.experiments.run.handoff`)."""
        for a in () if actions is None else actions:
            obs = self.loop.obs
            s = self.loop.step(a)
            self.buffer.add(obs, a, s.rewards, s.obs, s.terminated, s.truncated)

    def arrays(self) -> dict[str, torch.Tensor]:
        """The replay buffer's storage: saved to files of their own, restored in place."""
        return {f"buffer.{k}": v for k, v in self.buffer.arrays().items()}

    def policy_state(self) -> dict:
        """The trained policy alone, for a policy file (:mod:`acbook.policy`, chapter 11)."""
        from acbook.policy import policy_state

        return policy_state(self.actor, self.network_config)

    def state_dict(self) -> dict:
        return {**super().state_dict(), "debt": self._debt, "actor": self.actor.state_dict(),
                "critic": self.critic.state_dict(), "target": self.target.state_dict(),
                "temperature": self.temperature.state_dict(), "actor_opt": self.actor_opt.state_dict(),
                "critic_opt": self.critic_opt.state_dict(), "buffer": self.buffer.state_dict()}

    def load_state_dict(self, d: dict) -> None:
        super().load_state_dict(d)
        self._debt = d["debt"]
        for name in ("actor", "critic", "target", "actor_opt", "critic_opt", "temperature", "buffer"):
            getattr(self, name).load_state_dict(d[name])
