"""acbook.envs: wrapper stack, NEXT_STEP autoreset layout, seeding, snapshots, MuJoCo's warning."""

import warnings
from types import SimpleNamespace as NS

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers.vector import NormalizeObservation, NormalizeReward, RecordEpisodeStatistics

from acbook.envs import copy_obs_normalization, env_state, find_wrapper, make_vector_env, restore_env_state


def env_spec(id="CartPole-v1", num_envs=3, vectorization="sync", normalize_obs=False, normalize_reward=False,
             max_episode_steps=None):
    return NS(id=id, num_envs=num_envs, vectorization=vectorization, normalize_obs=normalize_obs,
              normalize_reward=normalize_reward, max_episode_steps=max_episode_steps)


def rollout(env, steps, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        if isinstance(env.single_action_space, gym.spaces.Discrete):
            a = rng.integers(0, 2, env.num_envs)
        else:
            a = rng.uniform(-1, 1, (env.num_envs, *env.single_action_space.shape)).astype(np.float32)
        out.append(env.step(a))
    return out


def test_wrapper_stack_order():
    env = make_vector_env(env_spec(normalize_obs=True, normalize_reward=True), 0)
    assert isinstance(env, NormalizeReward)
    assert isinstance(env.env, NormalizeObservation)
    assert isinstance(env.env.env, RecordEpisodeStatistics)
    assert isinstance(env.unwrapped, gym.vector.SyncVectorEnv)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert find_wrapper(make_vector_env(env_spec(), 0), NormalizeObservation) is None
    env.close()


def test_episode_returns_are_raw_under_reward_normalization():
    env = make_vector_env(env_spec(normalize_reward=True, max_episode_steps=7), 0)
    env.reset(seed=0)
    lengths, returns = [], []
    rewards = []
    for obs, r, term, trunc, info in rollout(env, 30):
        rewards.append(r)
        if "_episode" in info:
            lengths += list(info["episode"]["l"][info["_episode"]])
            returns += list(info["episode"]["r"][info["_episode"]])
    assert returns and np.allclose(returns, lengths)  # CartPole pays 1 per step, unnormalized
    assert not np.allclose(np.concatenate(rewards), np.round(np.concatenate(rewards)))  # the learner's are scaled


def test_time_limit_override_and_next_step_dummy():
    env = make_vector_env(env_spec(num_envs=2, max_episode_steps=3), 0)
    obs0, _ = env.reset(seed=5)
    steps = rollout(env, 8)
    trunc = np.array([s[3] for s in steps])
    rew = np.array([s[1] for s in steps])
    # 3-step episodes (CartPole cannot fall within 3 steps): truncated at steps 2 and 6
    assert trunc[:, 0].tolist() == [False, False, True, False, False, False, True, False]
    assert rew[3].tolist() == [0.0, 0.0]  # step 3 is the reset transition: reward 0
    final, reset = steps[2][0], steps[3][0]
    assert not np.allclose(final, reset)  # step 2 returned the real final observation
    assert np.all(np.abs(reset) <= 0.05)  # step 3 returned a fresh CartPole start state
    env.close()


def test_seeding_is_reproducible():
    def first(seed):
        env = make_vector_env(env_spec(), seed)
        o, _ = env.reset(seed=seed)
        return o, env.action_space.sample()
    (o1, a1), (o2, a2), (o3, _) = first(1), first(1), first(2)
    assert np.array_equal(o1, o2) and np.array_equal(a1, a2) and not np.array_equal(o1, o3)


@pytest.mark.parametrize("env_id", ["CartPole-v1", "InvertedPendulum-v5"])
def test_sync_snapshot_is_bit_exact(env_id):
    spec = env_spec(env_id, normalize_obs=True, normalize_reward=True, max_episode_steps=40)
    env = make_vector_env(spec, 0)
    env.reset(seed=0)
    rollout(env, 25, seed=1)
    snap = env_state(env)
    after = rollout(env, 60, seed=2)
    restored, obs = restore_env_state(make_vector_env(spec, 0), snap, seed=123)
    assert obs is None
    again = rollout(restored, 60, seed=2)
    for x, y in zip(after, again):
        for a, b in zip(x[:4], y[:4]):
            assert np.array_equal(a, b)
        assert x[4].keys() == y[4].keys()
        if "episode" in x[4]:
            assert np.array_equal(x[4]["episode"]["r"], y[4]["episode"]["r"])


def test_copy_obs_normalization_freezes():
    train = make_vector_env(env_spec(normalize_obs=True), 0)
    train.reset(seed=0)
    rollout(train, 20)
    ev = make_vector_env(env_spec(num_envs=2, normalize_obs=True), 1)
    copy_obs_normalization(train, ev)
    w, src = find_wrapper(ev, NormalizeObservation), find_wrapper(train, NormalizeObservation)
    assert np.array_equal(w.obs_rms.mean, src.obs_rms.mean) and w.obs_rms is not src.obs_rms
    count = w.obs_rms.count
    ev.reset(seed=0)
    rollout(ev, 5)
    assert w.obs_rms.count == count and not w.update_running_mean
    with pytest.raises(ValueError, match="only one of the two envs"):
        copy_obs_normalization(train, make_vector_env(env_spec(), 0))


def test_bad_vectorization():
    with pytest.raises(ValueError, match="env.vectorization"):
        make_vector_env(env_spec(vectorization="threads"), 0)


def test_settotalmass_warning_is_silenced(capfd):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        env = make_vector_env(env_spec("HalfCheetah-v5", num_envs=1), 0)
        env.reset(seed=0)
        env.close()
    assert "settotalmass" not in capfd.readouterr().err
    assert not [w for w in caught if "settotalmass" in str(w.message)]


def test_clip_obs_and_clip_reward_bound_the_normalized_values_and_survive_a_snapshot():
    spec = NS(**vars(env_spec("Hopper-v5", num_envs=2, normalize_obs=True, normalize_reward=True)),
              clip_obs=0.5, clip_reward=0.05)
    env = make_vector_env(spec, 0)
    plain = make_vector_env(NS(**{**vars(spec), "clip_obs": None, "clip_reward": None}), 0)
    env.reset(seed=0), plain.reset(seed=0)
    for (o, r, *_), (po, pr, *_) in zip(rollout(env, 40), rollout(plain, 40)):
        # the same stream, clipped after normalizing: clip(x, -c, c) of the unclipped values
        assert np.array_equal(o, np.clip(po, -0.5, 0.5)) and np.array_equal(r, np.clip(pr, -0.05, 0.05))
    assert np.abs(po).max() > 0.5 and np.abs(pr).max() > 0.05  # the bounds were hit
    assert env.single_observation_space.high.max() == 0.5 and o.dtype == np.float32
    env2, _ = restore_env_state(env, env_state(env), seed=0)   # a sync snapshot keeps the clips
    assert all(np.abs(o).max() <= 0.5 and np.abs(r).max() <= 0.05 for o, r, *_ in rollout(env2, 40))
    env2.close(), plain.close()


def test_observation_size_of_humanoid_versions_without_warnings():
    import warnings

    from acbook.envs import observation_size

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert observation_size("Humanoid-v4") == 376   # gymnasium's docs: v4 376, v5 348
        assert observation_size("Humanoid-v5") == 348
