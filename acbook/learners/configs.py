"""Each learner's settings, beside the learners that read them: ``A2CConfig`` (chapter 8),
``PPOConfig`` (chapter 9), ``SACConfig`` (chapter 10). Torch-free.

A config checks its own fields when it is built. What depends on the environment or the budget
as well (a PPO minibatch against ``num_envs × rollout_steps``, SAC's continuous actions) is
:meth:`problems`, which the learner calls once when it is built and a spec calls once when it is
resolved; the learners' per-step code checks nothing. Each ``name`` is the spec's ``algo.name``.
"""

from __future__ import annotations

import functools
from typing import Literal, Union

from acbook.configs import Bool, Config, EnvConfig, Float, NonNegFloat, NonNegInt, PosFloat, PosInt, UnitFloat

__all__ = ["A2CConfig", "PPOConfig", "SACConfig"]

Problems = list[tuple[str, str]]   # (dotted key, message), the spec's way of naming a setting


class A2CConfig(Config):
    """One-step / n-step actor-critic with optional GAE. See chapters 5 to 8."""

    name: Literal["actor_critic"] = "actor_critic"
    gamma: UnitFloat = 0.99                  # γ, discount factor
    rollout_steps: PosInt = 5                # steps per env per update
    nstep: PosInt = 5                        # n of the critic's n-step targets
    advantage: Literal["td", "gae"] = "td"   # one-step TD error or GAE(λ)
    lam: UnitFloat = 0.95                    # λ of GAE (used when advantage = gae)
    actor_lr: PosFloat = 1e-3
    critic_lr: PosFloat = 3e-3
    critic_updates: PosInt = 1               # critic gradient steps per update
    use_baseline: Bool = True                # False: advantages are n-step returns (REINFORCE-style)
    entropy_coef: NonNegFloat = 0.0
    max_grad_norm: PosFloat | None = 0.5     # None: no clipping
    diagnostics_every: PosInt = 10           # updates between per-env gradient statistics (actor_grad_var/snr)

    def problems(self, env: EnvConfig, total_steps: int | None = None) -> Problems:
        """Settings that cannot run together with ``env`` and the budget: none for A2C."""
        return []


class PPOConfig(Config):
    """PPO with the clipped surrogate. See chapter 9. Defaults: CleanRL's continuous-action PPO."""

    name: Literal["ppo"] = "ppo"
    gamma: UnitFloat = 0.99                  # γ, discount factor
    lam: UnitFloat = 0.95                    # λ of GAE
    rollout_steps: PosInt = 2048             # steps per env per update
    epochs: PosInt = 10                      # passes over each batch
    minibatch_size: PosInt = 64              # must divide env.num_envs × rollout_steps
    clip_eps: PosFloat = 0.2                 # ε: the ratio is clipped to [1 − ε, 1 + ε]
    lr: PosFloat = 3e-4
    lr_schedule: Literal["constant", "linear"] = "linear"  # linear: decays to 0 over the run
    ent_coef: NonNegFloat = 0.0              # entropy bonus
    vf_coef: NonNegFloat = 0.5               # weight of the value loss
    vf_clip: PosFloat | None = None          # clip V around its collecting value (None: off)
    max_grad_norm: PosFloat | None = 0.5     # global gradient-norm clip (None: off)
    target_kl: PosFloat | None = None        # stop the epochs once approx KL exceeds it (None: off)
    norm_adv: Bool = True                    # normalize advantages per minibatch
    log_advantages: Bool = False             # also log the raw advantages' mean and sign, V and its targets
    hidden_dtype: Literal["float32", "bfloat16"] = "float32"  # the hidden layers' matmuls (bfloat16: AMX)

    def problems(self, env: EnvConfig, total_steps: int | None = None) -> Problems:
        """The minibatches must tile the batch of ``env.num_envs × rollout_steps`` steps."""
        batch = env.num_envs * self.rollout_steps
        if batch % self.minibatch_size:
            return [("algo.minibatch_size", f"{self.minibatch_size} does not divide the batch "
                     f"env.num_envs × algo.rollout_steps = {env.num_envs} × {self.rollout_steps} = {batch}")]
        return []


class SACConfig(Config):
    """Soft actor-critic with twin Q critics and a replay buffer. See chapter 10.
    Defaults: the SAC paper's (and CleanRL's sac_continuous_action)."""

    name: Literal["sac"] = "sac"
    gamma: UnitFloat = 0.99                  # γ, discount factor
    tau: PosFloat = 0.005                    # Polyak step of the target critics, in (0, 1]
    batch_size: PosInt = 256
    buffer_size: PosInt = 1_000_000          # transitions kept (all envs together)
    learning_starts: NonNegInt = 5000        # env steps of uniformly random actions first
    actor_lr: PosFloat = 3e-4
    critic_lr: PosFloat = 3e-4               # also the temperature's, with alpha: auto
    alpha: Union[PosFloat, Literal["auto"]] = "auto"  # entropy temperature α, or learned
    target_entropy: Float | None = None      # with alpha: auto; None: −|A|
    utd: PosFloat = 1.0                      # gradient steps per env step
    twin: Bool = True                        # target and actor use min(Q1, Q2); False: Q1 alone
    hidden_dtype: Literal["float32", "bfloat16"] = "float32"  # the hidden layers' matmuls (bfloat16: AMX)
    probe_every: NonNegInt = 0               # env steps between critic-bias probes (0: none; probes.csv)

    def problems(self, env: EnvConfig, total_steps: int | None = None) -> Problems:
        """A minibatch the buffer can hold, learning that starts within the budget (when it is
        known), τ in (0, 1], two steps of every env in the buffer, and continuous actions."""
        errors = []
        if self.batch_size > self.buffer_size:
            errors.append(("algo.batch_size", f"{self.batch_size} is larger than algo.buffer_size = {self.buffer_size}"))
        if total_steps is not None and self.learning_starts > total_steps:
            errors.append(("algo.learning_starts", f"{self.learning_starts} is more than train.total_steps = "
                           f"{total_steps}: the run would never learn"))
        if self.tau > 1:
            errors.append(("algo.tau", f"must be in (0, 1], got {self.tau}"))
        if self.buffer_size < 2 * env.num_envs:
            errors.append(("algo.buffer_size", f"{self.buffer_size} holds fewer than 2 steps of env.num_envs = "
                           f"{env.num_envs} envs"))
        space = _action_space(env.id)
        if not (hasattr(space, "low") and len(space.shape) == 1):
            errors.append(("env.id", f"{env.id} has {type(space).__name__} actions; SAC here is for "
                           "continuous (1-D Box) actions: use ppo or actor_critic for discrete ones"))
        return errors


@functools.lru_cache(maxsize=None)
def _action_space(env_id: str):
    import gymnasium

    env = gymnasium.make(env_id)
    try:
        return env.action_space
    finally:
        env.close()
