"""acbook.policy: a finished seed's policy file acts as its learner did, with nothing else loaded."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch

from acbook import policy
from acbook.experiments.spec import load_spec, resolve
from acbook.learners.ppo import PPO
from acbook.learners.sac import SAC


def _trained(cls, spec_name: str, updates: int):
    spec = resolve(load_spec(f"specs/{spec_name}.yaml"), "smoke")
    lrn = cls(spec, 0)
    for _ in range(updates):
        lrn.update()
    return lrn


@pytest.mark.parametrize("cls, spec_name, updates", [(PPO, "ppo-hopper", 2), (SAC, "sac-humanoid", 120)])
def test_the_file_acts_as_the_learner(tmp_path, cls, spec_name, updates):
    lrn = _trained(cls, spec_name, updates)
    try:
        policy.save(tmp_path / policy.FILE, lrn)
        p = policy.load(tmp_path / policy.FILE)
        obs = torch.randn(7, lrn.loop.obs.shape[-1])
        want = lrn.policy(obs).deterministic()
        assert torch.equal(torch.as_tensor(p.act(obs.numpy())), want)
        norm = lrn.loop.env if lrn.env_config.normalize_obs else None
        assert (p.obs_rms is None) == (norm is None)
    finally:
        lrn.close()


def test_walk_measures_what_an_independent_loop_measures(tmp_path):
    lrn = _trained(SAC, "sac-humanoid", 120)    # Humanoid-v5, 50-step episodes, no normalization
    try:
        policy.save(tmp_path / policy.FILE, lrn)
        actor = lrn.actor
    finally:
        lrn.close()
    w = policy.walk(policy.load(tmp_path / policy.FILE), episodes=2, seed=5)
    env = gym.make("Humanoid-v5", max_episode_steps=50)
    for i in range(2):
        o, info = env.reset(seed=5 + i)
        x0, total, n, done = info["x_position"], 0.0, 0, False
        while not done:
            with torch.no_grad():
                a = actor(torch.as_tensor(o, dtype=torch.float32)[None]).deterministic()[0].numpy()
            o, r, te, tr, info = env.step(a)
            total, n, done = total + r, n + 1, te or tr
        assert w.returns[i] == pytest.approx(total, rel=1e-6) and w.lengths[i] == n
        assert w.distance[i] == pytest.approx(info["x_position"] - x0, abs=1e-9)
        assert w.velocity[i] == pytest.approx((info["x_position"] - x0) / (n * env.unwrapped.dt), abs=1e-9)
        assert sum(w.terms[i].values()) == pytest.approx(total, rel=1e-9)   # the terms add up to the reward
        assert w.clipped[i] == 0.0                                            # tanh stays inside the box
    env.close()


def test_clipped_share_is_the_share_of_sampled_components_the_box_clips(tmp_path):
    lrn = _trained(PPO, "ppo-hopper", 2)       # a Gaussian policy on Hopper's [-1, 1]^3
    try:
        policy.save(tmp_path / policy.FILE, lrn)
    finally:
        lrn.close()
    p = policy.load(tmp_path / policy.FILE)
    obs = np.random.default_rng(0).normal(size=(40, 11)).astype(np.float32)
    low, high = np.full(3, -1.0, np.float32), np.full(3, 1.0, np.float32)
    gen = torch.Generator().manual_seed(3)
    draws = np.stack([p.act(obs, deterministic=False, generator=gen) for _ in range(2000)])   # [2000, 40, 3]
    counted = float(((draws < low) | (draws > high)).mean())
    share = policy.clipped_share(p, obs, low, high)
    assert 0.01 < share < 0.99
    assert share == pytest.approx(counted, abs=5 * np.sqrt(share * (1 - share) / draws.size) + 0.002)
    half = policy.clipped_share(p, obs, low / 2, high / 2)
    assert half > share                       # a narrower box clips more


def test_a_squashed_policy_never_leaves_its_box(tmp_path):
    lrn = _trained(SAC, "sac-humanoid", 120)
    try:
        policy.save(tmp_path / policy.FILE, lrn)
    finally:
        lrn.close()
    p = policy.load(tmp_path / policy.FILE)
    env = gym.make("Humanoid-v5")
    box, obs_dim = env.action_space, env.observation_space.shape[0]
    env.close()
    obs = np.random.default_rng(0).normal(size=(5, obs_dim)).astype(np.float32)
    assert policy.clipped_share(p, obs, box.low, box.high) == 0.0
    draws = np.stack([p.act(obs, deterministic=False) for _ in range(200)])
    assert ((draws >= box.low) & (draws <= box.high)).all()


@pytest.mark.parametrize("cls, spec_name, updates", [(PPO, "ppo-humanoid", 1), (SAC, "sac-humanoid", 120)])
def test_the_policy_in_a_checkpoint_acts_as_the_learner(cls, spec_name, updates):
    spec = resolve(load_spec(f"specs/{spec_name}.yaml"), "smoke")
    lrn = _trained(cls, spec_name, updates)     # ppo-humanoid: EnvPool, normalized observations
    try:
        p = policy.from_checkpoint({"learner": lrn.state_dict()}, spec)
        obs = torch.randn(7, lrn.loop.obs.shape[-1])
        assert torch.equal(torch.as_tensor(p.act(obs.numpy())), lrn.policy(obs).deterministic())
        norm = policy._envs.find_wrapper(lrn.loop.env, gym.wrappers.vector.NormalizeObservation)
        if spec.env.normalize_obs:
            np.testing.assert_array_equal(p.obs_rms["mean"].numpy(), norm.obs_rms.mean)
            assert p.obs_rms["count"] == norm.obs_rms.count
        else:
            assert p.obs_rms is None
    finally:
        lrn.close()


def test_a_checkpoint_without_an_actor_is_named():
    spec = resolve(load_spec("specs/sac-humanoid.yaml"), "smoke")
    with pytest.raises(ValueError, match="no actor in its learner state"):
        policy.from_checkpoint({"learner": {"critic": {}}}, spec)


class _Payload:
    def __reduce__(self):
        return (open, ("PWNED", "w"))


def test_a_policy_file_that_needs_code_is_refused_and_runs_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / policy.FILE
    torch.save({"format": 1, "x": _Payload()}, path, pickle_module=pickle)
    with pytest.raises(ValueError, match="is not a policy file"):
        policy.load(path)
    assert not (tmp_path / "PWNED").exists()
