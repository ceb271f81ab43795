"""acbook.learners.a2c: episode boundaries in the learner, the Break-It metrics, resume, NaN.

Boundary cases run on a deterministic chain env defined here, with the critic forced to a
constant c, so every target has a closed form written out by hand.
"""

import io

import gymnasium as gym
import numpy as np
import pytest
import torch

from acbook.learners.a2c import ActorCritic, targets_and_advantages
from acbook.learners.diagnostics import grad_spread
from acbook.experiments.spec import Spec

torch.set_num_threads(1)
GAMMA, C = 0.9, 0.5


class Chain(gym.Env):
    """Observation = steps taken; reward 1 per step; terminal after ``length`` steps."""

    observation_space = gym.spaces.Box(0.0, np.inf, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, length=3):
        self.length = length

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0], np.float32), {}

    def step(self, action):
        self.t += 1
        return np.array([self.t], np.float32), 1.0, self.t >= self.length, False, {}


gym.register("AcbookTestChain-v0", entry_point=Chain, kwargs={"length": 3})
gym.register("AcbookTestLongChain-v0", entry_point=Chain, kwargs={"length": 1000})


def make_spec(env_id="CartPole-v1", *, env=None, algo=None, network=None, num_envs=4):
    d = {
        "id": "test-ac", "seeds": [0], "train": {"total_steps": 1000},
        "env": {"id": env_id, "num_envs": num_envs, **(env or {})},
        "algo": {"name": "actor_critic", "rollout_steps": 8, "nstep": 5, "gamma": GAMMA, **(algo or {})},
        "network": {"hidden": [16], **(network or {})},
    }
    return Spec.model_validate(d)


def constant_critic(learner, c=C):
    with torch.no_grad():
        learner.net.critic[-1].weight.zero_()
        learner.net.critic[-1].bias.fill_(c)


def batch_targets(learner):
    b = learner.collect()
    with torch.no_grad():
        values = learner.net.value(b.obs)
    targets, adv, returns = targets_and_advantages(b, values, learner.config)
    return b, targets, adv, returns


# ---------------------------------------------------------------- episode boundaries


def test_terminated_no_bootstrap_and_dummy_step_masked():
    lrn = ActorCritic(make_spec("AcbookTestChain-v0", num_envs=2, algo={"advantage": "td"}), 0)
    constant_critic(lrn)
    b, y, adv, _ = batch_targets(lrn)
    # steps 0,1,2 | reset | 4,5,6 | reset: terminal at 2 and 6, NEXT_STEP dummies at 3 and 7
    assert b.mask[:, 0].tolist() == [True, True, True, False, True, True, True, False]
    assert b.terminated[:, 0].tolist() == [False, False, True, False, False, False, True, False]
    assert b.rewards[3].tolist() == [0.0, 0.0]
    expected_y = [1 + GAMMA + GAMMA**2, 1 + GAMMA, 1.0]  # no γ^k c: the episode terminated
    assert torch.allclose(y[b.mask][::2], torch.tensor(expected_y * 2))
    expected_adv = [1 + GAMMA * C - C, 1 + GAMMA * C - C, 1 - C]
    assert torch.allclose(adv[b.mask][::2], torch.tensor(expected_adv * 2))


def test_truncation_bootstraps_from_final_observation():
    lrn = ActorCritic(make_spec("AcbookTestLongChain-v0", num_envs=2, env={"max_episode_steps": 3}), 0)
    constant_critic(lrn)
    b, y, _, _ = batch_targets(lrn)
    assert b.truncated[:, 0].tolist() == [False, False, True, False, False, False, True, False]
    assert b.mask[:, 0].tolist() == [True, True, True, False, True, True, True, False]
    # the final obs (t=3) is not terminal: its value c enters with γ^(steps to it)
    expected = [1 + GAMMA + GAMMA**2 + GAMMA**3 * C, 1 + GAMMA + GAMMA**2 * C, 1 + GAMMA * C]
    assert torch.allclose(y[b.mask][::2], torch.tensor(expected * 2))


def test_rollout_end_bootstrap_and_prev_done_across_rollouts():
    lrn = ActorCritic(make_spec("AcbookTestChain-v0", num_envs=1, algo={"rollout_steps": 6}), 0)
    constant_critic(lrn)
    b, y, _, _ = batch_targets(lrn)  # steps 0,1,2T | dummy | 4,5 (cut by the rollout's end)
    assert torch.allclose(y[4:, 0], torch.tensor([1 + GAMMA + GAMMA**2 * C, 1 + GAMMA * C]))
    b, y, _, _ = batch_targets(lrn)  # step 0 ends that episode, step 1 is its dummy
    assert b.mask[:3, 0].tolist() == [True, False, True]
    assert y[0, 0].item() == pytest.approx(1.0)
    lrn = ActorCritic(make_spec("AcbookTestChain-v0", num_envs=1, algo={"rollout_steps": 7}), 0)
    b, _, _, _ = batch_targets(lrn)
    assert b.terminated[-1, 0]
    b, _, _, _ = batch_targets(lrn)  # the previous rollout ended an episode: step 0 is a dummy
    assert b.mask[:2, 0].tolist() == [False, True]


def test_no_baseline_uses_reward_to_go():
    lrn = ActorCritic(make_spec("AcbookTestChain-v0", num_envs=1, algo={"use_baseline": False, "nstep": 1}), 0)
    constant_critic(lrn)
    b, y, adv, returns = batch_targets(lrn)
    assert torch.equal(adv, returns)
    assert torch.allclose(adv[:3, 0], torch.tensor([1 + GAMMA + GAMMA**2, 1 + GAMMA, 1.0]))
    assert torch.allclose(y[:3, 0], torch.tensor([1 + GAMMA * C, 1 + GAMMA * C, 1.0]))  # critic: 1-step


def test_gae_with_lam_zero_is_td():
    b1, _, adv_td, _ = batch_targets(ActorCritic(make_spec(algo={"advantage": "td"}), 3))
    b2, _, adv_gae, _ = batch_targets(ActorCritic(make_spec(algo={"advantage": "gae", "lam": 0.0}), 3))
    assert torch.equal(b1.actions, b2.actions)
    assert torch.allclose(adv_td, adv_gae)


def test_metrics_use_only_valid_steps():
    spec = make_spec("AcbookTestChain-v0", num_envs=2, algo={"advantage": "td"})
    a, b = ActorCritic(spec, 1), ActorCritic(spec, 1)
    m = a.update()
    batch, _, adv, _ = batch_targets(b)  # the same rollout, collected by an identical learner
    assert m["valid_frac"] == pytest.approx(0.75)
    assert m["adv_mean"] == pytest.approx(adv[batch.mask].mean().item(), rel=1e-6)


# ---------------------------------------------------------------- the update


EXPECTED_METRICS = {"actor_loss", "critic_loss", "entropy", "explained_variance", "actor_grad_norm",
                    "critic_grad_norm", "kl", "value_error", "value_corr", "adv_mean", "adv_std",
                    "actor_grad_var", "actor_grad_snr"}


@pytest.mark.parametrize("env_id,shared", [("CartPole-v1", False), ("CartPole-v1", True),
                                           ("InvertedPendulum-v5", False), ("Pendulum-v1", True)])
def test_update_metrics_finite(env_id, shared):
    algo = {"critic_updates": 2, "diagnostics_every": 1}
    lrn = ActorCritic(make_spec(env_id, network={"shared": shared}, algo=algo), 0)
    before = {k: p.clone() for k, p in lrn.net.named_parameters()}
    for _ in range(2):
        m = lrn.update()
    assert EXPECTED_METRICS <= set(m)
    assert all(np.isfinite(v) for k, v in m.items() if k != "value_corr"), m
    assert m["kl"] >= 0 and m["actor_grad_var"] > 0
    assert lrn.env_steps == 2 * 8 * 4 and lrn.updates == 2
    assert all(not torch.equal(before[k], p) for k, p in lrn.net.named_parameters())
    lrn.close()


def test_continuous_actions_clipped_for_env_only():
    lrn = ActorCritic(make_spec("InvertedPendulum-v5", network={"log_std_init": 2.0}), 0)
    b = lrn.collect()
    high = lrn.loop.env.single_action_space.high
    assert b.actions.abs().max() > float(high.max())  # log_prob sees the unclipped sample
    assert np.abs(lrn.loop.env_action(b.actions[0])).max() <= float(high.max())


def test_no_baseline_has_larger_gradient_variance():
    def var(use_baseline):
        algo = {"use_baseline": use_baseline, "rollout_steps": 32, "diagnostics_every": 1}
        lrn = ActorCritic(make_spec(algo=algo, num_envs=8), 0)
        return np.mean([lrn.update()["actor_grad_var"] for _ in range(3)])
    assert var(False) > 10 * var(True)


def test_grad_stats_only_every_k_updates_and_training_unchanged():
    grad_keys = {"actor_grad_var", "actor_grad_snr"}
    every = {k: ActorCritic(make_spec(algo={"diagnostics_every": k, "nstep": 3}), 0) for k in (1, 3)}
    m = {k: [lrn.update() for _ in range(7)] for k, lrn in every.items()}
    assert [i for i, row in enumerate(m[3]) if grad_keys <= set(row)] == [0, 3, 6]
    assert all(not grad_keys & set(row) for i, row in enumerate(m[3]) if i % 3)
    for i, (row1, row3) in enumerate(zip(m[1], m[3])):  # the same run: the statistics use no RNG
        assert row3 == {k: v for k, v in row1.items() if i % 3 == 0 or k not in grad_keys}
    for (k, p), q in zip(every[1].net.state_dict().items(), every[3].net.state_dict().values()):
        assert torch.equal(p, q), k


def test_nstep_at_least_the_rollout_reuses_the_returns():
    lrn = ActorCritic(make_spec(algo={"nstep": 8}), 0)  # rollout_steps 8
    b = lrn.collect()
    values = torch.randn(9, 4)
    targets, _, returns = targets_and_advantages(b, values, lrn.config)
    assert targets is returns


def with_algo(spec, **values):
    """`spec` with algo fields that validation refuses (an infinite step size), set unchecked."""
    return spec.model_copy(update={"algo": spec.algo.model_copy(update=values)})


def test_a_non_finite_update_raises_naming_it():
    """The metrics are checked once per update, after it (no check, no host sync inside it)."""
    lrn = ActorCritic(with_algo(make_spec(), critic_lr=float("inf")), 0)
    lrn.update()  # the infinite step turns the critic's parameters into inf/nan; its loss was finite
    with pytest.raises(FloatingPointError, match=r"^update 2: critic_loss is nan$"):
        lrn.update()
    lrn = ActorCritic(with_algo(make_spec(), actor_lr=float("inf")), 0)
    with pytest.raises(FloatingPointError, match=r"^update 1: kl is nan$"):
        lrn.update()  # the step that left π non-finite is caught in its own update, through kl


# ---------------------------------------------------------------- episodes, evaluation, resume


def test_pop_episodes():
    lrn = ActorCritic(make_spec("AcbookTestChain-v0", num_envs=2), 0)
    lrn.update()
    eps = lrn.pop_episodes()
    assert [e["env_step"] for e in eps] == [6, 6, 14, 14]  # steps 2 and 6 of 2 envs, counted after the step
    assert all(e["return"] == 3.0 and e["length"] == 3 for e in eps)
    assert lrn.pop_episodes() == []


def test_evaluate_does_not_change_training():
    spec = make_spec(env={"normalize_obs": True})
    a, b = ActorCritic(spec, 0), ActorCritic(spec, 0)
    a.update(), b.update()
    returns = a.evaluate(3, deterministic=False)
    assert len(returns) == 3 and all(r >= 1 for r in returns)
    assert a.evaluate(2, deterministic=True)
    assert a.update() == b.update()
    for (k, p), q in zip(a.net.named_parameters(), b.net.parameters()):
        assert torch.equal(p, q), k


def _run(lrn, n):
    return [lrn.update() for _ in range(n)], lrn.pop_episodes()


@pytest.mark.parametrize("env_id,env", [("CartPole-v1", {"normalize_obs": True, "normalize_reward": True}),
                                        ("InvertedPendulum-v5", {"normalize_obs": True})])
def test_resume_is_bit_exact(env_id, env):
    spec = make_spec(env_id, env=env, algo={"advantage": "gae", "critic_updates": 2})
    full = ActorCritic(spec, 7)
    m_full, eps_full = _run(full, 6)
    eval_full = full.evaluate(2, deterministic=False)

    first = ActorCritic(spec, 7)
    m1, eps1 = _run(first, 3)
    buf = io.BytesIO()
    torch.save(first.state_dict(), buf)  # through bytes, as the runner's checkpoint
    first.close()
    buf.seek(0)
    second = ActorCritic(spec, 99)  # a different seed: everything must come from the checkpoint
    second.load_state_dict(torch.load(buf, weights_only=False))
    m2, eps2 = _run(second, 3)

    assert m1 + m2 == m_full
    assert eps1 + eps2 == eps_full
    assert second.env_steps == full.env_steps and second.updates == full.updates
    for (k, p), q in zip(full.net.state_dict().items(), second.net.state_dict().values()):
        assert torch.equal(p, q), k
    assert second.evaluate(2, deterministic=False) == eval_full


def test_grad_stats_match_a_per_env_backward_loop():
    lrn = ActorCritic(make_spec("InvertedPendulum-v5", network={"shared": True}), 0)
    b, _, adv, _ = batch_targets(lrn)
    obs, mask = b.obs[:-1], b.mask
    var, snr = grad_spread(lrn.net, obs, b.actions, adv, mask)
    params = list(lrn.net.actor_parameters().values())
    grads = []
    for i in range(obs.shape[1]):  # plain autograd, one env at a time
        m = mask[:, i].float()
        lp = lrn.net.dist(obs[:, i]).log_prob(b.actions[:, i])
        loss = -(lp * adv[:, i] * m).sum() / m.sum()
        grads.append(torch.cat([g.reshape(-1) for g in torch.autograd.grad(loss, params)]))
    g = torch.stack(grads).double()
    n = g.shape[0]
    ref_var = ((g - g.mean(0)) ** 2).sum().item() / (n - 1)
    ref_snr = (g.mean(0).pow(2).sum().item() - ref_var / n) / (ref_var / n)
    assert var == pytest.approx(ref_var, rel=1e-4) and snr == pytest.approx(ref_snr, rel=1e-3, abs=1e-4)


def test_trunk_cosine_matches_plain_autograd():
    spec = make_spec(network={"shared": True, "hidden": [16, 16]})
    a, b = ActorCritic(spec, 2), ActorCritic(spec, 2)
    m = a.update()
    batch, y, adv, _ = batch_targets(b)  # the same rollout, collected by an identical learner
    obs, mask = batch.obs[:-1], batch.mask
    trunk = [p for k, p in b.net.named_parameters() if k.startswith("backbone.")]
    lp = b.net.dist(obs).log_prob(batch.actions)
    actor = -(lp * adv)[mask].mean()  # written out here, not with acbook.losses
    critic = ((b.net.value(obs) - y) ** 2)[mask].mean()
    ga, gc = (torch.cat([g.reshape(-1) for g in torch.autograd.grad(loss, trunk)]).double().numpy()
              for loss in (actor, critic))
    ref = ga @ gc / (np.linalg.norm(ga) * np.linalg.norm(gc))
    assert m["trunk_grad_cos"] == pytest.approx(ref, rel=1e-4, abs=1e-6)
    assert {"trunk_grad_cos", "critic_kl"}.isdisjoint(ActorCritic(make_spec(), 2).update())  # no trunk


def test_critic_kl_is_the_policy_change_of_a_hand_made_critic_step():
    spec = make_spec(network={"shared": True, "hidden": [16, 16], "init": "default"},
                     algo={"max_grad_norm": None, "critic_lr": 0.05})  # a visible policy change
    a, b = ActorCritic(spec, 4), ActorCritic(spec, 4)
    m = a.update()
    batch, y, _, _ = batch_targets(b)
    obs, mask = batch.obs[:-1], batch.mask
    with torch.no_grad():
        p_old = torch.softmax(b.net.dist(obs).logits.double(), -1)
    opt = torch.optim.Adam(b.net.critic_parameters().values(), lr=spec.algo.critic_lr)  # fresh, as in a
    ((b.net.value(obs) - y) ** 2)[mask].mean().backward()
    opt.step()
    with torch.no_grad():
        p_new = torch.softmax(b.net.dist(obs).logits.double(), -1)
    ref = (p_old * (p_old.log() - p_new.log())).sum(-1)[mask].mean().item()
    assert ref > 1e-4 and m["critic_kl"] == pytest.approx(ref, rel=1e-3)
