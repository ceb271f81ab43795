"""The EnvPool backend against gymnasium's Humanoid-v5: interface, autoreset, seeding, dynamics.

EnvPool's state cannot be set from outside, but gymnasium's can: every EnvPool observation holds
qpos[2:] and qvel, the whole state up to the (x, y) position, on which a flat floor makes the
dynamics not depend (the observation leaves it out). So each check below sets a gymnasium env to
the state EnvPool is in, applies the same action to both, and compares what comes out. Found
differences (also in acbook.envs' docstring): EnvPool embeds its own MuJoCo build, so one step
agrees to about 1e-5 of each block's range (contact forces a few 1e-4), not exactly (gymnasium
against itself under the same check is exact); its info's x_position is not qpos[0]; where termination and the time limit fall on the
same step EnvPool says terminated=False, which the adapter corrects; its reset noise comes from
its own random stream.

The env checks are marked slow (`make test-all`); `make test` keeps the spec check at the end.
"""

from types import SimpleNamespace as NS

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.wrappers.vector import NormalizeObservation, RecordEpisodeStatistics

pytest.importorskip("envpool")

from acbook.envs import EnvPoolVectorEnv, env_state, find_wrapper, make_vector_env, restore_env_state  # noqa: E402
from acbook.experiments.spec import SpecError, parse_spec, resolve  # noqa: E402
from acbook.paths import specs_dir  # noqa: E402

ID = "Humanoid-v5"
# The observation's blocks (gymnasium's Humanoid-v5 documentation): 22 + 23 + 13*10 + 13*6 + 17 + 13*6.
BLOCKS = {"qpos[2:]": 22, "qvel": 23, "cinert": 130, "cvel": 78, "qfrc_actuator": 17, "cfrc_ext": 78}
TERMS = ("reward_survive", "reward_forward", "reward_ctrl", "reward_contact")


def spec(num_envs=4, max_episode_steps=None, normalize_obs=False):
    return NS(id=ID, num_envs=num_envs, vectorization="sync", normalize_obs=normalize_obs, normalize_reward=False,
              max_episode_steps=max_episode_steps, backend="envpool", threads=2)


def blocks(x):
    out, i = {}, 0
    for name, n in BLOCKS.items():
        out[name], i = x[..., i:i + n], i + n
    return out


@pytest.mark.slow
def test_interface_matches_gymnasium():
    env = make_vector_env(spec(), 0)
    ref = gym.make(ID)
    assert isinstance(env, RecordEpisodeStatistics) and isinstance(env.unwrapped, EnvPoolVectorEnv)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert sum(BLOCKS.values()) == 348 == ref.observation_space.shape[0]
    assert env.single_observation_space.shape == ref.observation_space.shape
    assert env.single_observation_space.dtype == ref.observation_space.dtype == np.float64
    assert np.array_equal(env.single_action_space.low, ref.action_space.low)
    assert np.array_equal(env.single_action_space.high, ref.action_space.high)
    assert env.action_space.shape == (4, 17)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 348) and obs.dtype == np.float64
    env.close()


@pytest.mark.slow
def test_next_step_autoreset_and_episode_statistics():
    """Step 3 ends by the time limit; step 4 is a reset transition: reward 0, its action ignored."""
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.4, 0.4, (5, 2, 17))
    runs = []
    for reset_action in (0.0, 0.4):
        env = make_vector_env(spec(num_envs=2, max_episode_steps=3), 1)
        env.reset(seed=1)
        a = acts.copy()
        a[3] = reset_action
        runs.append([env.step(x) for x in a])
        env.close()
    steps = runs[0]
    assert [bool(s[3].all()) for s in steps] == [False, False, True, False, False]  # truncated
    assert not any(s[2].any() for s in steps)  # the humanoid stands for three steps
    assert np.all(steps[3][1] == 0) and np.all(steps[3][4]["elapsed_step"] == 0)
    assert np.array_equal(steps[3][0], runs[1][3][0]) and np.array_equal(steps[4][0], runs[1][4][0])
    info = steps[2][4]
    assert info["_episode"].all() and np.all(info["episode"]["l"] == 3)
    assert np.allclose(info["episode"]["r"], steps[0][1] + steps[1][1] + steps[2][1])
    assert "_episode" not in steps[3][4] or not steps[3][4]["_episode"].any()


@pytest.mark.slow
def test_seeding_like_gymnasium_sub_env_i_gets_seed_plus_i():
    env = EnvPoolVectorEnv(ID, 3, 7)
    a, _ = env.reset(seed=7)
    env.step(np.zeros((3, 17)))
    b, _ = env.reset(seed=7)  # reseeding rebuilds the pool: the same initial states again
    c, _ = env.reset()        # no seed: the stream goes on
    one = EnvPoolVectorEnv(ID, 1, 8)
    d, _ = one.reset(seed=8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.array_equal(a[1], d[0])
    big = 3_964_924_996  # derived seeds (evaluation) go past int32, EnvPool's seed type
    e, _ = EnvPoolVectorEnv(ID, 2, big).reset(seed=big)
    assert np.array_equal(e, EnvPoolVectorEnv(ID, 2, big - (2**31 - 2**16)).reset()[0])
    env.close()
    one.close()


@pytest.mark.slow
def test_reset_noise_is_uniform_plus_minus_0_01_around_the_initial_pose():
    """Both draw qpos = init_qpos + U(-0.01, 0.01) and qvel likewise (std 0.01 / sqrt(3))."""
    n = 256
    obs, _ = EnvPoolVectorEnv(ID, n, 0).reset(seed=0)
    ref = gym.make(ID).unwrapped
    init = np.concatenate([ref.init_qpos[2:], ref.init_qvel])
    noise = obs[:, :45] - init
    assert np.abs(noise).max() <= 0.01
    assert np.abs(noise.mean()) < 4 * 0.01 / np.sqrt(3) / np.sqrt(n * 45)
    assert noise.std() == pytest.approx(0.01 / np.sqrt(3), rel=0.02)
    gym_obs, _ = gym.vector.SyncVectorEnv([lambda: gym.make(ID)] * 8).reset(seed=0)
    assert np.abs(gym_obs[:, :45] - init).max() <= 0.01


def _gym_from(ref, obs):
    """Put gymnasium's humanoid into the state an EnvPool observation shows (x, y set to 0)."""
    ref.set_state(np.concatenate([[0.0, 0.0], obs[:22]]), obs[22:45])


@pytest.mark.slow
def test_one_step_from_the_same_state_matches_gymnasium():
    n, steps = 4, 120
    env = EnvPoolVectorEnv(ID, n, 3)
    ref = gym.make(ID).unwrapped
    ref.reset(seed=0)
    rng = np.random.default_rng(3)
    obs, _ = env.reset(seed=3)
    worst = dict.fromkeys(BLOCKS, 0.0)
    scale = dict.fromkeys(BLOCKS, 0.0)
    term_worst = dict.fromkeys(TERMS, 0.0)
    compared = ends = 0
    for _ in range(steps):
        a = rng.uniform(-0.5, 0.5, (n, 17))  # some beyond the bounds: MuJoCo clamps, the ctrl cost does not
        nxt, r, te, tr, info = env.step(a)
        z = nxt[:, 0]
        healthy = (z > 1.0) & (z < 2.0)
        stepped = info["elapsed_step"] > 0
        assert np.array_equal(te[stepped], ~healthy[stepped])   # the health rule on qpos[2]
        total = sum(info[k] for k in TERMS)
        assert r.dtype == np.float64                            # as gymnasium's, though EnvPool
        assert np.allclose(r, total, atol=0, rtol=1e-6)         # rounds it to float32 first
        assert np.array_equal(info["reward_survive"][stepped], 5.0 * healthy[stepped])
        for i in np.flatnonzero(stepped):
            _gym_from(ref, obs[i])
            g_obs, g_r, g_te, _, g_info = ref.step(a[i])
            assert g_te == te[i]
            assert g_info["reward_ctrl"] == pytest.approx(info["reward_ctrl"][i], abs=1e-12)
            assert g_info["reward_ctrl"] == pytest.approx(-0.1 * np.sum(a[i] ** 2), abs=1e-12)
            for k in TERMS:
                term_worst[k] = max(term_worst[k], abs(g_info[k] - info[k][i]))
            for k, (x, y) in zip(BLOCKS, zip(blocks(nxt[i]).values(), blocks(g_obs).values())):
                worst[k] = max(worst[k], float(np.abs(x - y).max()))
                scale[k] = max(scale[k], float(np.abs(y).max()))
            compared += 1
            ends += bool(g_te)
        obs = nxt
    assert compared > 0.9 * n * steps and ends >= 10  # many steps, many falls
    assert term_worst["reward_survive"] == 0 and term_worst["reward_ctrl"] < 1e-12
    assert term_worst["reward_forward"] < 0.02 and term_worst["reward_contact"] < 0.02
    assert worst["qfrc_actuator"] < 1e-9       # gear * clamped ctrl: the same arithmetic
    for k in BLOCKS:                          # the other blocks: another MuJoCo build, not bit-equal
        assert worst[k] <= 1e-3 * scale[k], (k, worst[k], scale[k])
    env.close()


@pytest.mark.slow
def test_gymnasium_against_itself_is_exact_under_the_same_check():
    """The control for the check above: the residual there is EnvPool's, not the method's."""
    a_env, b_env = gym.make(ID).unwrapped, gym.make(ID).unwrapped
    obs, _ = a_env.reset(seed=0)
    b_env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(30):
        act = rng.uniform(-0.5, 0.5, 17)
        _gym_from(b_env, obs)
        obs, *_ = a_env.step(act)
        b_obs, *_ = b_env.step(act)
        assert np.allclose(obs, b_obs, rtol=1e-9, atol=1e-9)


@pytest.mark.slow
def test_zero_action_episode_length_matches_gymnasium():
    """Doing nothing, the humanoid falls after 40 or 41 steps in both (over 32 sub-envs)."""
    def lengths(env):
        env.reset(seed=0)
        length = np.zeros(env.num_envs, int)
        for t in range(1, 200):
            _, _, te, tr, _ = env.step(np.zeros((env.num_envs, 17)))
            length[(te | tr) & (length == 0)] = t
            if length.all():
                return length
        raise AssertionError("an episode did not end in 200 steps")

    ours = lengths(EnvPoolVectorEnv(ID, 32, 0))
    ref, theirs = gym.make(ID), []
    for seed in range(32):  # one env, reseeded: building 32 MuJoCo models would take seconds
        ref.reset(seed=seed)
        for t in range(1, 200):
            _, _, te, tr, _ = ref.step(np.zeros(17))
            if te or tr:
                break
        theirs.append(t)
    assert (ours.min(), ours.max()) == (min(theirs), max(theirs))


@pytest.mark.slow
def test_termination_on_the_time_limit_step_is_kept():
    """Falling on the last step: gymnasium says terminated and truncated; so does the adapter."""
    ref = gym.make(ID, max_episode_steps=40)
    ref.reset(seed=0)
    for _ in range(40):
        *_, g_te, g_tr, _ = ref.step(np.zeros(17))
    assert g_te and g_tr
    env = EnvPoolVectorEnv(ID, 8, 0, max_episode_steps=40)
    env.reset(seed=0)
    for _ in range(40):
        obs, _, te, tr, info = env.step(np.zeros((8, 17)))
    fallen = ~((obs[:, 0] > 1.0) & (obs[:, 0] < 2.0))
    assert tr.all() and fallen.any() and np.array_equal(te, fallen)


@pytest.mark.slow
def test_snapshot_keeps_statistics_only_and_restore_reseeds():
    for normalize in (True, False):
        env = make_vector_env(spec(num_envs=2, normalize_obs=normalize), 0)
        env.reset(seed=0)
        for _ in range(5):
            env.step(np.zeros((2, 17)))
        state = env_state(env)
        assert state["kind"] == "stats"
        env, obs = restore_env_state(env, state, seed=11)
        if normalize:  # the statistics carried over, then the reset's batch of 2 was added
            assert find_wrapper(env, NormalizeObservation).obs_rms.count == pytest.approx(state["obs_rms"].count + 2)
        else:          # fresh episodes from the new seed
            assert np.array_equal(obs, EnvPoolVectorEnv(ID, 2, 11).reset(seed=11)[0])
        env.close()


def _humanoid_spec(**env) -> str:
    d = yaml.safe_load((specs_dir() / "ppo-humanoid.yaml").read_text())
    for key in ("backend", "threads"):   # the committed spec picks EnvPool; start from the default
        d["env"].pop(key, None)
    d["env"].update(env)
    return yaml.safe_dump(d)


def test_spec_backend_defaults_to_gymnasium_and_refuses_ids_envpool_lacks():
    assert resolve(parse_spec(_humanoid_spec()), "smoke").env.backend == "gymnasium"
    sf = parse_spec(_humanoid_spec(backend="envpool", threads=2))
    assert resolve(sf, "smoke").env.backend == "envpool"
    # The gymnasium backend hashes as before these fields existed (committed results stay fresh).
    plain, explicit = (resolve(parse_spec(_humanoid_spec(**kw)), "smoke") for kw in ({}, {"backend": "gymnasium"}))
    assert plain.content_hash() == explicit.content_hash() != resolve(sf, "smoke").content_hash()
    assert resolve(sf, "smoke").model_dump()["env"]["threads"] == 2
    with pytest.raises(SpecError) as info:
        parse_spec(_humanoid_spec(id="Humanoid-v2", backend="envpool"))
    assert [p for p, _ in info.value.errors] == ["env.backend"]
    assert "EnvPool has no env 'Humanoid-v2'" in str(info.value)
