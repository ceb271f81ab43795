"""PPO with the clipped surrogate (chapter 9): one batch, several epochs of minibatch steps.

One :meth:`PPO.update` is one pass of the chapter's loop:

1. collect ``rollout_steps`` steps in each of ``num_envs`` envs with the current π_θ, keeping
   log π_θ(a|s) of every action (``Rollout.log_probs``: the "old" policy of the ratio);
2. GAE(λ) advantages and λ-returns from the collecting critic (:func:`acbook.returns.gae`):
   bootstrap on truncation, not on termination; autoreset dummy steps masked out;
3. ``epochs`` passes over the batch in shuffled minibatches of ``minibatch_size``: one Adam step
   (eps 1e-5, global gradient-norm clip) on ``ppo_clip_loss + vf_coef · ppo_value_loss −
   ent_coef · entropy``, advantages normalized per minibatch when ``norm_adv``; the epochs stop
   early once the approximate KL to the collecting policy exceeds ``target_kl``.

The learning rate decays linearly to 0 over the run's budget with ``lr_schedule: linear``. Continuous
actions are stored unclipped and clipped only for the env (:class:`acbook.learners.rollout.EnvLoop`).

Metrics of ``update``: ``policy_loss``, ``value_loss``, ``entropy``, ``approx_kl``,
``clip_frac`` (means over the minibatch steps taken), ``explained_variance`` (collecting critic
against the λ-returns), ``lr``, ``epochs`` (epochs run) and ``valid_frac``.

With ``log_advantages`` the metrics add :func:`advantage_stats` of each batch; ``warm_start``
takes a trained critic and normalization from another run (``train.warm_start``, chapter 10).

Opt-in measurement (chapter 9's "epochs on one batch"): set ``learner.epoch_log = []`` and every
``update`` appends :func:`epoch_stats` of the whole batch before the first epoch and after each
one. It costs one forward pass of the batch per epoch, draws no random numbers and leaves the
training trajectory unchanged.
"""

from __future__ import annotations

import functools
import math

import torch

from acbook import envs as _envs
from acbook.learners.base import LearnerBase
from acbook.learners.configs import PPOConfig
from acbook.learners.optim import clipped_step
from acbook.learners.rng import seeded
from acbook.learners.rollout import Rollout
from acbook.losses import approx_kl, clip_fraction, explained_variance, ppo_clip_loss, ppo_value_loss
from acbook.nets import ActorCriticNet
from acbook.returns import gae

__all__ = ["PPO", "PPOConfig", "advantage_stats", "epoch_stats", "normalized"]


def normalized(adv: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(Â − mean) / (std + 1e-8) over the valid entries of a minibatch (invalid ones: 0)."""
    valid = adv[mask]
    if valid.numel() < 2:
        return torch.where(mask, adv - valid.mean() if valid.numel() else adv, torch.zeros_like(adv))
    out = (adv - valid.mean()) / (valid.std() + 1e-8)
    return torch.where(mask, out, torch.zeros_like(out))


def advantage_stats(f: "_Flat") -> dict[str, float]:
    """The raw GAE advantages of a batch (before any normalization) and the critic against its
    targets, over the valid steps: ``adv_mean``, ``adv_std``, ``adv_neg_frac`` (share below 0),
    ``value_mean`` (V of the collecting critic) and ``target_mean`` (the λ-returns). Chapter 10."""
    adv, m = f.adv[f.mask], f.mask
    return {"adv_mean": adv.mean().item(), "adv_std": adv.std().item(),
            "adv_neg_frac": (adv < 0).float().mean().item(), "value_mean": f.values_old[m].mean().item(),
            "target_mean": f.returns[m].mean().item()}


def epoch_stats(net, f: "_Flat", clip_eps: float, epoch: int) -> dict:
    """The importance weights w = π_new/π_old of a whole batch under ``net``, without gradient.

    ``ratio`` holds w of the valid steps ([valid]); beside it their std and max, the clip
    fraction (share with |w − 1| > ``clip_eps``) and the approximate KL(old ‖ new). See chapter 9.
    """
    with torch.no_grad():
        logp = net.dist(f.states).log_prob(f.actions)
        ratio = torch.exp(logp - f.logp_old)[f.mask]
        return {"epoch": epoch, "ratio": ratio, "ratio_std": ratio.std().item(),
                "ratio_max": ratio.max().item(), "approx_kl": approx_kl(logp, f.logp_old, f.mask).item(),
                "clip_frac": clip_fraction(logp, f.logp_old, clip_eps, f.mask).item()}


class PPO(LearnerBase):
    """Chapter 9's PPO learner (the runner's contract: :class:`acbook.learners.base.Learner`).

    ``PPO(PPOConfig(...), seed, env="CartPole-v1")``, or ``PPO(spec, seed)``: see
    :class:`acbook.learners.base.LearnerBase` for the other arguments."""

    Config = PPOConfig
    FINITE = ("policy_loss", "value_loss")

    def __init__(self, config: PPOConfig, seed: int, **setup):
        super().__init__(config, seed, **setup)
        env, a = self.loop.env, self.config
        self.net = seeded(self.seed, lambda: ActorCriticNet.from_spec(
            env.single_observation_space, env.single_action_space, self.network_config,
            hidden_dtype=getattr(torch, a.hidden_dtype))).to(self.device)
        self.policy = functools.partial(self.net.dist, dtype=torch.float32)  # collection and evaluation
        self.opt = torch.optim.Adam(self.net.parameters(), lr=a.lr, eps=1e-5, foreach=True)
        self.batch = a.rollout_steps * self.loop.num_envs
        self.epoch_log: list[dict] | None = None  # a list: record epoch_stats in every update

    @property
    def total_updates(self) -> int:
        """The updates the budget ``total_steps`` plans: what ``lr_schedule: linear`` decays over."""
        if self.total_steps is None:
            raise ValueError("PPO: lr_schedule 'linear' decays over the run's budget: pass total_steps= "
                             "or train with learn(total_steps)")
        return max(1, math.ceil(self.total_steps / self.batch))

    def learning_rate(self) -> float:
        """``lr``, times 1 − (updates done) / (updates planned) with ``lr_schedule: linear``."""
        a = self.config
        frac = 1.0 - self.updates / self.total_updates if a.lr_schedule == "linear" else 1.0
        return a.lr * max(frac, 0.0)

    def update(self) -> dict[str, float]:
        """One rollout, then ``epochs`` epochs of clipped-surrogate minibatch steps. See chapter 9."""
        a = self.config
        lr = self.learning_rate()
        for group in self.opt.param_groups:
            group["lr"] = lr
        b = self.loop.collect(self.policy, a.rollout_steps, self.generator)
        with torch.no_grad():
            values = self.net.value(b.obs)  # [T+1, N]: the collecting critic
            if self.net.hidden_dtype != torch.float32:  # log π_old in the arithmetic the ratio uses
                b.log_probs = self.net.dist(b.states).log_prob(b.actions)
        adv, returns = gae(b.rewards, values, b.terminated, b.truncated, gamma=a.gamma, lam=a.lam)
        flat = _Flat(b, adv, returns, values[:-1])
        stats, epochs = [], 0
        self._log_epoch(flat, 0)
        for epochs in range(1, a.epochs + 1):
            order = torch.randperm(self.batch, generator=self.generator, device=self.device)
            shuffled = flat[order]  # one gather per epoch; the minibatches are slices of it
            for start in range(0, self.batch, a.minibatch_size):
                stats.append(self.minibatch_step(shuffled[start:start + a.minibatch_size]))
            self._log_epoch(flat, epochs)
            if a.target_kl is not None and stats[-1]["approx_kl"] > a.target_kl:
                break  # the policy has moved far enough from the one that collected the batch
        self.updates += 1
        mean = {k: sum(s[k] for s in stats) / len(stats) for k in stats[0]}
        extra = advantage_stats(flat) if a.log_advantages else {}
        metrics = {**mean, "explained_variance": explained_variance(values[:-1], returns, b.mask).item(),
                   "lr": lr, "epochs": epochs, "valid_frac": b.mask.float().mean().item(), **extra}
        return self.checked(metrics)

    def minibatch_step(self, f: "_Flat") -> dict[str, float]:
        """One Adam step on the clipped surrogate, the (clipped) value loss and the entropy bonus."""
        a, m = self.config, f.mask
        dist = self.net.dist(f.states)
        logp = dist.log_prob(f.actions)
        adv = normalized(f.adv, m) if a.norm_adv else f.adv
        policy_loss = ppo_clip_loss(logp, f.logp_old, adv, a.clip_eps, mask=m)
        value_loss = ppo_value_loss(self.net.value(f.states), f.values_old, f.returns, a.vf_clip, mask=m)
        entropy = dist.entropy()[m].mean()
        loss = policy_loss + a.vf_coef * value_loss - a.ent_coef * entropy
        clipped_step(self.opt, self.net.parameters(), loss, a.max_grad_norm)
        return {"policy_loss": policy_loss.item(), "value_loss": value_loss.item(),
                "entropy": entropy.item(), "approx_kl": approx_kl(logp, f.logp_old, m).item(),
                "clip_frac": clip_fraction(logp, f.logp_old, a.clip_eps, m).item()}

    def _log_epoch(self, f: "_Flat", epoch: int) -> None:
        if self.epoch_log is not None:
            self.epoch_log.append(epoch_stats(self.net, f, self.config.clip_eps, epoch))

    def warm_start(self, d: dict, keep: list[str]) -> None:
        """From a finished run's state ``d``: its critic's weights and/or its normalization
        statistics; the actor, the optimizer and everything else stay fresh. See chapter 10."""
        if "critic" in keep:
            if self.net.shared:
                raise ValueError("train.warm_start.keep: 'critic' needs separate networks (network.shared: false)")
            self.net.critic.load_state_dict({k.removeprefix("critic."): v for k, v in d["net"].items()
                                             if k.startswith("critic.")})
        if "normalization" in keep:
            _envs.set_normalization(self.loop.env, *_envs.normalization(d["loop"]["env"]))

    def policy_state(self) -> dict:
        """The trained policy alone, for a policy file (:mod:`acbook.policy`, chapter 11)."""
        from acbook.policy import policy_state

        return policy_state(self.net, self.network_config)

    def state_dict(self) -> dict:
        return {**super().state_dict(), "net": self.net.state_dict(), "opt": self.opt.state_dict()}

    def load_state_dict(self, d: dict) -> None:
        super().load_state_dict(d)
        self.net.load_state_dict(d["net"])
        self.opt.load_state_dict(d["opt"])


class _Flat:
    """A rollout flattened over (T, N) into the [T·N] arrays the minibatches index: ``flat[idx]``
    gathers the rows ``idx`` of every array, ``flat[i:j]`` slices them."""

    FIELDS = ("states", "actions", "logp_old", "mask", "adv", "returns", "values_old")

    def __init__(self, b: Rollout | None, adv=None, returns=None, values_old=None):
        if b is None:
            return
        n = b.rewards.numel()
        self.states = b.states.reshape(n, *b.states.shape[2:])
        self.actions = b.actions.reshape(n, *b.actions.shape[2:])
        self.logp_old, self.mask = b.log_probs.reshape(n), b.mask.reshape(n)
        self.adv, self.returns, self.values_old = adv.reshape(n), returns.reshape(n), values_old.reshape(n)

    def __getitem__(self, idx) -> "_Flat":
        out = _Flat(None)
        for k in self.FIELDS:
            setattr(out, k, getattr(self, k)[idx])
        return out
