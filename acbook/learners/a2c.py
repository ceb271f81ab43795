"""The on-policy, n-step actor-critic of chapter 8, with the Break-It Lab's measurements.

One :meth:`ActorCritic.update` is one pass of the chapter's loop:

1. sample ``rollout_steps`` steps in each of ``num_envs`` environments with π_θ;
2. compute targets and advantages from the critic *that collected the batch* (as in the lecture's
   walkthrough): n-step critic targets y_t (``algo.nstep``; n=1 is the lecture's TD target), and
   advantages Â_t = δ_t (``advantage="td"``) or GAE(λ) (``"gae"``). With ``use_baseline=False`` the
   advantage is the rollout's reward-to-go G_t (bootstrapped only where the rollout cuts an
   episode), REINFORCE-style, and the critic is still trained, so its lag is still measured;
3. fit the critic: ``critic_updates`` Adam steps on the squared error at ``critic_lr``;
4. one actor Adam step on −Σ log π · Â − ``entropy_coef`` · H at ``actor_lr``.

NEXT_STEP autoreset transitions are masked out of targets' use, losses and statistics.
Advantages are not normalized: normalizing would centre them and act as a baseline, which would
hide what the ``no_baseline`` variant of the Break-It Lab removes.

With ``network.shared``, the backbone belongs to both optimizers: critic steps move it at
``critic_lr`` and the actor step at ``actor_lr`` (A3C-style sharing with the chapter's two rates).

Metrics of ``update`` (means over the rollout's valid, non-dummy steps): ``actor_loss``
(pg_loss − entropy_coef · entropy), ``pg_loss``, ``critic_loss`` (mean squared error at the first
critic step, i.e. of the collecting critic), ``entropy``, ``explained_variance`` (collecting
critic vs its targets), ``actor_grad_norm`` and ``critic_grad_norm`` (before clipping; the
critic's at its first step), ``adv_mean``, ``adv_std``, ``valid_frac`` (share of steps that are
not autoreset dummies), and the Break-It Lab's measurements from
:mod:`acbook.learners.diagnostics`: ``kl`` (KL(π_before ‖ π_after) on the rollout's states),
``actor_grad_var`` and ``actor_grad_snr`` (only on every ``algo.diagnostics_every``-th update,
the first included, absent from the others), ``value_error`` and ``value_corr`` (critic lag
against the rollout's reward-to-go G_t, bootstrapped only at its end). With ``network.shared``
only: ``trunk_grad_cos`` and ``critic_kl``, KL(π_before ‖ π after the critic's steps): how far
the critic alone moved π.
"""

from __future__ import annotations

import torch

from acbook.learners import diagnostics as probe
from acbook.learners.base import LearnerBase
from acbook.learners.configs import A2CConfig
from acbook.learners.optim import clipped_step
from acbook.learners.rng import seeded
from acbook.learners.rollout import Rollout
from acbook.losses import explained_variance, masked_mean, policy_gradient_loss, value_loss
from acbook.nets import ActorCriticNet
from acbook.returns import gae, nstep_targets, td_errors

__all__ = ["A2CConfig", "ActorCritic", "targets_and_advantages"]


def targets_and_advantages(b: Rollout, values: torch.Tensor, algo: A2CConfig):
    """(critic targets, advantages, reward-to-go), each [T, N], from the collecting critic's
    ``values`` [T+1, N]: n-step targets (``algo.nstep``), and TD(0) or GAE(λ) advantages, or the
    rollout's reward-to-go itself without a baseline. See chapters 5, 6 and 8."""
    r, te, tr, a = b.rewards, b.terminated, b.truncated, algo
    returns = nstep_targets(r, values, te, tr, gamma=a.gamma, n=r.shape[0])
    targets = returns if a.nstep >= r.shape[0] else (  # n >= T: the same windows, not recomputed
        nstep_targets(r, values, te, tr, gamma=a.gamma, n=a.nstep))
    if not a.use_baseline:
        adv = returns  # REINFORCE-style: V is not subtracted
    elif a.advantage == "td":
        adv = td_errors(r, values, te, gamma=a.gamma)
    else:
        adv, _ = gae(r, values, te, tr, gamma=a.gamma, lam=a.lam)
    return targets, adv, returns


class ActorCritic(LearnerBase):
    """Chapter 8's actor-critic learner (the runner's contract: :class:`acbook.learners.base.Learner`).

    ``ActorCritic(A2CConfig(...), seed, env="CartPole-v1")``, or ``ActorCritic(spec, seed)``: see
    :class:`acbook.learners.base.LearnerBase`. :meth:`update` returns the metrics listed in the
    module docstring; ``kl`` is checked finite with the losses, so an actor step that left π
    non-finite stops the run in its own update."""

    Config = A2CConfig
    FINITE = ("critic_loss", "actor_loss", "kl")

    def __init__(self, config: A2CConfig, seed: int, **setup):
        super().__init__(config, seed, **setup)
        env, a = self.loop.env, self.config
        self.net = seeded(self.seed, lambda: ActorCriticNet.from_spec(
            env.single_observation_space, env.single_action_space, self.network_config)).to(self.device)
        self.policy = self.net.dist
        self.actor_opt = torch.optim.Adam(self.net.actor_parameters().values(), lr=a.actor_lr)
        self.critic_opt = torch.optim.Adam(self.net.critic_parameters().values(), lr=a.critic_lr)

    # ------------------------------------------------------------ the update

    def collect(self) -> Rollout:
        """``rollout_steps`` steps of every env with the current π_θ."""
        return self.loop.collect(self.net.dist, self.config.rollout_steps, self.generator)

    def fit_critic(self, b: Rollout, targets: torch.Tensor) -> dict[str, float]:
        """``critic_updates`` Adam steps on the critic's masked squared error."""
        a, out = self.config, {}
        for k in range(a.critic_updates):
            loss = value_loss(self.net.value(b.states), targets, b.mask)
            norm = clipped_step(self.critic_opt, self.net.critic_parameters().values(), loss, a.max_grad_norm)
            if k == 0:
                out = {"critic_loss": loss.item(), "critic_grad_norm": norm}
        return out

    def actor_step(self, b: Rollout, adv: torch.Tensor) -> dict[str, float]:
        """One Adam step on −mean(log π(a|s) · Â) − entropy_coef · H."""
        a = self.config
        dist = self.net.dist(b.states)
        entropy = masked_mean(dist.entropy(), b.mask)
        pg_loss = policy_gradient_loss(dist.log_prob(b.actions), adv, b.mask)
        actor_loss = pg_loss - a.entropy_coef * entropy
        norm = clipped_step(self.actor_opt, self.net.actor_parameters().values(), actor_loss, a.max_grad_norm)
        return {"actor_loss": actor_loss.item(), "pg_loss": pg_loss.item(),
                "entropy": entropy.item(), "actor_grad_norm": norm}

    def update(self) -> dict[str, float]:
        """One rollout, then one actor-critic update (chapter 8's loop), measured for the lab."""
        a, b = self.config, self.collect()
        with torch.no_grad():
            values = self.net.value(b.obs)  # [T+1, N], from the critic that collected the batch
            before = self.net.dist(b.states)
        targets, adv, returns = targets_and_advantages(b, values, a)
        lab = probe.before_critic(self.net, b, targets, adv, a.entropy_coef)
        metrics = self.fit_critic(b, targets)
        lab |= probe.after_critic(self.net, b, before, adv, spread=self.updates % a.diagnostics_every == 0)
        metrics |= self.actor_step(b, adv)
        self.updates += 1
        v, valid_adv = values[:-1], adv[b.mask]
        metrics |= {"explained_variance": explained_variance(v, targets, b.mask).item(),
                    "kl": probe.policy_kl(before, self.net, b.states, b.mask),
                    "adv_mean": valid_adv.mean().item(), "adv_std": valid_adv.std(unbiased=False).item(),
                    **probe.value_lag(v, returns, b.mask), "valid_frac": b.mask.float().mean().item(), **lab}
        return self.checked(metrics)

    # ------------------------------------------------------------ checkpoints

    def policy_state(self) -> dict:
        """The trained policy alone, for a policy file (:mod:`acbook.policy`, chapter 11)."""
        from acbook.policy import policy_state

        return policy_state(self.net, self.network_config)

    def state_dict(self) -> dict:
        return {**super().state_dict(), "net": self.net.state_dict(),
                "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict()}

    def load_state_dict(self, d: dict) -> None:
        super().load_state_dict(d)
        self.net.load_state_dict(d["net"])
        self.actor_opt.load_state_dict(d["actor_opt"])
        self.critic_opt.load_state_dict(d["critic_opt"])
