"""Tests for acbook.buffers.ReplayBuffer against a real gymnasium vector env.

The expected transitions come from the test's own record of what the environments returned,
kept with a plain loop beside the buffer: per environment, every step as (obs, action, reward,
next_obs, terminated, truncated, is_reset_step), where a reset step is the one after an episode
ended (gymnasium 1.x NEXT_STEP autoreset).
"""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from acbook.buffers import ReplayBuffer, Transitions

TIME_LIMITS = (7, 9, 11, 13)  # one per environment: episode ends fall at different slots


def make_envs():
    fns = [lambda k=k: gym.wrappers.TimeLimit(gym.make("CartPole-v1").unwrapped, max_episode_steps=k)
           for k in TIME_LIMITS]
    return gym.vector.SyncVectorEnv(fns)


def run(buffer, steps, seed=0):
    """Step the envs with random actions into ``buffer``; return the independent per-env record."""
    envs = make_envs()
    rng = np.random.default_rng(seed)
    obs, _ = envs.reset(seed=seed)
    record = [[] for _ in TIME_LIMITS]
    prev_done = np.zeros(len(TIME_LIMITS), bool)
    for _ in range(steps):
        a = rng.integers(0, 2, size=len(TIME_LIMITS))
        nxt, r, term, trunc, _ = envs.step(a)
        buffer.add(obs, a, r, nxt, term, trunc)
        for n in range(len(TIME_LIMITS)):
            record[n].append((obs[n].copy(), int(a[n]), float(r[n]), nxt[n].copy(),
                              bool(term[n]), bool(trunc[n]), bool(prev_done[n])))
        prev_done = term | trunc
        obs = nxt
    envs.close()
    return record


def key(obs, a, r, next_obs, term):
    return (np.asarray(obs, np.float32).tobytes(), int(a), float(r),
            np.asarray(next_obs, np.float32).tobytes(), bool(term))


def true_transitions(record, last=None):
    """Keys of the real (non-reset) transitions, of the last ``last`` steps of each env if given."""
    keys = set()
    for steps in record:
        for obs, a, r, nxt, term, _trunc, reset in (steps if last is None else steps[-last:]):
            if not reset:
                keys.add(key(obs, a, r, nxt, term))
    return keys


def sampled_keys(batch: Transitions):
    return [key(o, a, r, n, t) for o, a, r, n, t in
            zip(batch.obs.numpy(), batch.actions.numpy(), batch.rewards.numpy(),
                batch.next_obs.numpy(), batch.terminated.numpy())]


def cartpole_buffer(capacity):
    return ReplayBuffer(capacity, len(TIME_LIMITS), (4,), (), act_dtype=torch.int64)


def test_record_has_both_kinds_of_episode_end():
    record = run(cartpole_buffer(4000), 300)
    flags = [(s[4], s[5]) for steps in record for s in steps]
    assert any(t for t, _ in flags) and any(tr for _, tr in flags)
    assert sum(s[6] for steps in record for s in steps) > 20  # many reset steps


def test_samples_are_real_transitions_never_reset_steps():
    buf = cartpole_buffer(4000)  # never wraps in 300 steps
    record = run(buf, 300)
    truth = true_transitions(record)
    resets = {key(o, a, r, n, t) for steps in record for o, a, r, n, t, _, reset in steps if reset}
    assert truth.isdisjoint(resets)
    assert len(buf) == len(truth)  # every real transition is stored, nothing else
    g = torch.Generator().manual_seed(1)
    got = sampled_keys(buf.sample(20_000, g))
    assert set(got) <= truth  # no cross-episode pair, no reset step
    assert set(got) == truth  # and every stored one is reachable
    # truncated steps bootstrap: terminated stays False and next_obs is the real final observation
    trunc = [s for steps in record for s in steps if s[5] and not s[4] and not s[6]]
    assert trunc and all(key(o, a, r, n, t) in truth for o, a, r, n, t, _, _ in trunc)


def test_sampling_is_uniform_over_valid_transitions():
    buf = cartpole_buffer(4000)
    run(buf, 100)
    n = len(buf)
    g = torch.Generator().manual_seed(2)
    counts = {}
    for k in sampled_keys(buf.sample(200 * n, g)):
        counts[k] = counts.get(k, 0) + 1
    c = np.array(list(counts.values()))
    assert len(c) == n
    chi2 = ((c - 200) ** 2 / 200).sum()  # df = n - 1, mean n - 1, sd sqrt(2(n-1))
    assert abs(chi2 - (n - 1)) < 5 * np.sqrt(2 * (n - 1))


def test_wrap_around_keeps_exactly_the_last_slots():
    slots = 23  # small ring, wraps many times in 200 steps
    buf = cartpole_buffer(slots * len(TIME_LIMITS))
    record = run(buf, 200, seed=3)
    # the ring holds the last slots - 1 steps of each env (one slot is the written-ahead next obs)
    window = true_transitions(record, last=slots - 1)
    assert len(buf) == len(window)
    got = set(sampled_keys(buf.sample(20_000, torch.Generator().manual_seed(4))))
    assert got == window
    older = true_transitions(record) - true_transitions(record, last=slots - 1)
    assert older and got.isdisjoint(older)


def test_capacity_rounds_to_num_envs_and_rejects_bad_input():
    buf = ReplayBuffer(10, 3, (2,), (1,))
    assert (buf.slots, buf.capacity) == (3, 9)
    with pytest.raises(ValueError, match="at least 2"):
        ReplayBuffer(3, 2, (2,))
    with pytest.raises(ValueError, match="no valid transition"):
        buf.sample(4, torch.Generator())
    with pytest.raises(ValueError, match=r"obs must have shape \[3, 2\]"):
        buf.add(np.zeros((3, 3)), np.zeros((3, 1)), np.zeros(3), np.zeros((3, 2)), np.zeros(3), np.zeros(3))
    z = np.zeros((3, 2))
    buf.add(z, np.zeros((3, 1)), np.zeros(3), z + 1, np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="obs differs from next_obs"):
        buf.add(z, np.zeros((3, 1)), np.zeros(3), z + 1, np.zeros(3), np.zeros(3))
    with pytest.raises(TypeError, match="torch.Generator"):
        buf.sample(4, None)


def restored(a: ReplayBuffer) -> ReplayBuffer:
    """A fresh buffer given ``a``'s arrays and state as the runner's checkpoint restores them
    (:mod:`acbook.experiments.run.checkpoint`): the arrays read back in place, then the small state."""
    b = cartpole_buffer(a.capacity)
    for name, t in b.arrays().items():
        t.copy_(a.arrays()[name])
    b.load_state_dict(json.loads(json.dumps(a.state_dict())))  # plain values only
    return b


def test_resume_gives_identical_samples_and_continues_identically():
    a = cartpole_buffer(60 * len(TIME_LIMITS))
    run(a, 150, seed=5)
    b = restored(a)
    assert b.state_dict() == a.state_dict() and len(b) == len(a)
    ga, gb = torch.Generator().manual_seed(6), torch.Generator()
    gb.set_state(ga.get_state())
    for _ in range(3):
        x, y = a.sample(256, ga), b.sample(256, gb)
        for f in ("obs", "actions", "rewards", "next_obs", "terminated"):
            assert torch.equal(getattr(x, f), getattr(y, f)), f
    # both keep going from the same ring position and episode-end flags
    step = (np.ones((4, 4), np.float32), np.zeros(4, np.int64), np.ones(4), np.full((4, 4), 2.0), np.zeros(4), np.ones(4))
    last = a.obs[a.pos].clone()
    for buf in (a, b):
        buf.add(last, *step[1:])
    for name, t in a.arrays().items():
        assert torch.equal(t, b.arrays()[name]), name


def test_load_state_dict_refuses_another_layout_and_changes_nothing():
    a = cartpole_buffer(40)
    run(a, 5)
    wrong = ReplayBuffer(40, 4, (5,), (), act_dtype=torch.int64)
    with pytest.raises(ValueError, match=r"obs_shape is \[4\] in the checkpoint but \[5\] in this buffer"):
        wrong.load_state_dict(a.state_dict())
    with pytest.raises(ValueError, match="pos must be in"):
        wrong.load_state_dict({**wrong.state_dict(), "pos": 99})
    assert wrong.state_dict()["steps"] == 0


def test_an_unchecked_buffer_skips_the_checks_and_stores_the_same():
    checked, unchecked = cartpole_buffer(40), ReplayBuffer(40, 4, (4,), (), act_dtype=torch.int64, checked=False)
    run(checked, 12)
    run(unchecked, 12)
    for name, t in checked.arrays().items():
        assert torch.equal(t, unchecked.arrays()[name]), name
    z = np.zeros((4, 4))
    unchecked.add(z + 5, np.zeros(4), np.zeros(4), z, np.zeros(4), np.zeros(4))  # obs does not continue: not checked
    with pytest.raises(ValueError, match="obs differs from next_obs"):
        checked.add(z + 5, np.zeros(4), np.zeros(4), z, np.zeros(4), np.zeros(4))
