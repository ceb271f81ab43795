"""Tests for acbook.returns: the lecture's worked examples, episode boundaries, identities.

Expected values come from the lecture or from the plain-Python reference loops below, never
from the code under test. The identities checked, for one rollout of length T:

- GAE with lam=0 is the TD error; with lam=1 it is the bootstrapped Monte Carlo return minus V.
- GAE is the lambda-weighted mixture of n-step advantages Â(n)_t = y(n)_t - V_t. With no
  episode end, only n <= T-t steps are available and Â(n) = Â(T-t) for every longer n, so the
  infinite mixture (1-lam) sum_{n>=1} lam^(n-1) Â(n)_t becomes the finite form

      A_t = (1-lam) sum_{n=1}^{T-t-1} lam^(n-1) Â(n)_t + lam^(T-t-1) Â(T-t)_t,

  the tail weight going to the longest available n-step advantage. With episode ends the same
  holds with T-t replaced by L_t, the number of steps from t to the end of its episode or of
  the rollout (chapter 6).
"""

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from acbook.returns import (
    autoreset_mask,
    compute_gae,
    discounted_return,
    gae,
    mc_targets,
    nstep_targets,
    reward_to_go,
    td_errors,
    td_targets,
)

# ---------------------------------------------------------------- reference loops (plain Python)
# One trajectory each, lists of floats in, list of floats out, written straight from the math.


def ref_mc(r, gamma, dones):
    out, g = [0.0] * len(r), 0.0
    for t in reversed(range(len(r))):
        g = r[t] + (0.0 if dones[t] else gamma * g)
        out[t] = g
    return out


def ref_td_errors(r, v, term, gamma):
    return [r[t] + (0.0 if term[t] else gamma * v[t + 1]) - v[t] for t in range(len(r))]


def ref_nstep(r, v, term, trunc, gamma, n):
    T, out = len(r), []
    for t in range(T):
        y, k = 0.0, 0
        while True:
            y += gamma**k * r[t + k]
            last = term[t + k] or trunc[t + k] or t + k == T - 1 or k == n - 1
            if last:
                if not term[t + k]:
                    y += gamma ** (k + 1) * v[t + k + 1]
                break
            k += 1
        out.append(y)
    return out


def ref_gae(r, v, term, trunc, gamma, lam):
    """Forward sum A_t = sum_l (gamma lam)^l delta_{t+l} up to the episode's (or rollout's) end."""
    delta = ref_td_errors(r, v, term, gamma)
    T, out = len(r), []
    for t in range(T):
        a, k = 0.0, 0
        while t + k < T:
            a += (gamma * lam) ** k * delta[t + k]
            if term[t + k] or trunc[t + k]:
                break
            k += 1
        out.append(a)
    return out


def steps_to_end(term, trunc):
    """L_t: steps from t to the end of its episode (inclusive) or of the rollout."""
    T, out = len(term), []
    for t in range(T):
        k = 1
        while t + k - 1 < T - 1 and not (term[t + k - 1] or trunc[t + k - 1]):
            k += 1
        out.append(k)
    return out


def f64(x):
    return torch.tensor(x, dtype=torch.float64)


def close(actual, expected, tol=1e-9):
    as64 = lambda x: torch.as_tensor(x, dtype=torch.float64).numpy()  # noqa: E731
    np.testing.assert_allclose(as64(actual), as64(expected), rtol=tol, atol=tol)


# ---------------------------------------------------------------- the lecture's numbers


def test_lecture_gae_exercise():
    # Build It box: rewards [1,1,1], values [5,6,7,8], no dones, gamma .99, lam .95.
    # delta_t = r_t + .99 V_{t+1} - V_t:
    #   1 + 5.94 - 5 = 1.94,  1 + 6.93 - 6 = 1.93,  1 + 7.92 - 7 = 1.92.
    # gamma lam = .9405.  A_2 = 1.92
    # A_1 = 1.93 + .9405 * 1.92    = 1.93 + 1.80576    = 3.73576
    # A_0 = 1.94 + .9405 * 3.73576 = 1.94 + 3.51348228 = 5.45348228
    exact = [5.45348228, 3.73576, 1.92]
    adv = compute_gae(f64([1, 1, 1]), f64([5, 6, 7, 8]), [0, 0, 0])
    close(adv, exact)
    close(compute_gae([1, 1, 1], [5, 6, 7, 8], [0, 0, 0]), exact, tol=1e-5)  # list path
    # The lecture prints 5.46 because it rounds A_1 to 3.74 first: near, but not the exact value.
    assert abs(adv[0].item() - 5.46) > 1e-3
    assert abs(adv[0].item() - 5.46) < 0.01
    advantages, returns = gae(f64([1, 1, 1]), f64([5, 6, 7, 8]))
    close(advantages, exact)
    close(returns, [5 + 5.45348228, 6 + 3.73576, 7 + 1.92])  # lambda-returns = A + V


def test_lecture_gae_exercise_as_nstep_mixture():
    # The same A_0 as the lambda-mixture of n-step advantages (T - t = 3, so n = 1, 2, 3):
    #   Â(1) = 1 + .99*6 - 5                         = 1.94
    #   Â(2) = 1 + .99 + .9801*7 - 5                 = 3.8507
    #   Â(3) = 1 + .99 + .9801 + .970299*8 - 5       = 5.732492
    #   A_0  = .05*1.94 + .05*.95*3.8507 + .95^2*5.732492
    #        = .097 + .18290825 + 5.17357403         = 5.45348228
    r, v = f64([1, 1, 1]), f64([5, 6, 7, 8])
    adv = [nstep_targets(r, v, gamma=0.99, n=n)[0].item() - 5 for n in (1, 2, 3)]
    close(adv, [1.94, 3.8507, 5.732492])
    close(0.05 * adv[0] + 0.05 * 0.95 * adv[1] + 0.95**2 * adv[2], 5.45348228)
    close(gae(r, v, gamma=0.99, lam=0.95)[0][0], 5.45348228)


def test_chain_mc_targets():
    # Chapter 4: A -> B -> C -> terminal with rewards 1, 3, 5.
    assert mc_targets([1, 3, 5]).tolist() == [9.0, 8.0, 5.0]
    assert reward_to_go([1, 3, 5], dones=[0, 0, 1]).tolist() == [9.0, 8.0, 5.0]
    assert reward_to_go is mc_targets


HALL_R = [-1, -1, -1, -1, 10]
HALL_TERM = [0, 0, 0, 0, 1]
# values[t] = V̂(s_{t+1}); the lecture gives V̂(s2) = 7.2 and V̂(s3) = 8.0. The value after the
# terminal step (99) must be ignored.
HALL_V = [0.0, 7.2, 8.0, 5.0, 9.0, 99.0]


def test_hallway_mc_td_nstep():
    # Chapters 5 and 6, gamma = 1.
    assert mc_targets(HALL_R, dones=HALL_TERM)[0].item() == 6.0
    assert td_targets(HALL_R, HALL_V, HALL_TERM, gamma=1.0)[0].item() == pytest.approx(6.2)
    two = nstep_targets(HALL_R, HALL_V, HALL_TERM, gamma=1.0, n=2)
    assert two[0].item() == pytest.approx(6.0)  # -1 - 1 + 8.0
    five = nstep_targets(HALL_R, HALL_V, HALL_TERM, gamma=1.0, n=5)
    assert five.tolist() == [6.0, 7.0, 8.0, 9.0, 10.0]  # all real rewards: MC
    assert nstep_targets(HALL_R, HALL_V, HALL_TERM, gamma=1.0, n=50).tolist() == five.tolist()


@pytest.mark.parametrize(
    "gamma, lecture",
    [(1.0, 5.0), (0.99, 4.90), (0.9, 4.10), (0.5, 1.94), (0.0, 1.0)],
)
def test_discount_five_ones(gamma, lecture):
    # Chapter 7: five rewards of 1. Exact value from the geometric sum (1 - gamma^5) / (1 - gamma).
    exact = 5.0 if gamma == 1.0 else (1 - gamma**5) / (1 - gamma)
    g = discounted_return(f64([1, 1, 1, 1, 1]), gamma)
    assert g.shape == ()
    assert g.item() == pytest.approx(exact, abs=1e-12)
    assert g.item() == pytest.approx(lecture, abs=0.005)  # the lecture rounds to 2 decimals
    assert discounted_return(torch.ones(5, 3), gamma).shape == (3,)


def test_discounted_return_exact_values():
    assert discounted_return(f64([1] * 5), 0.9).item() == pytest.approx(4.0951, abs=1e-12)
    assert discounted_return(f64([1] * 5), 0.5).item() == 1.9375
    assert discounted_return(f64([1] * 5), 0.99).item() == pytest.approx(4.90099501, abs=1e-12)
    assert discounted_return([]).item() == 0.0


# ---------------------------------------------------------------- episode boundaries

R4 = [1.0, 2.0, 3.0, 4.0]
V4 = [10.0, 20.0, 30.0, 40.0, 50.0]


def test_gae_cut_at_terminated_and_truncated():
    # gamma = lam = 1, the episode ends at step 1; values[2] = 30 is V(obs after step 1).
    adv, _ = gae(R4, V4, terminated=[0, 1, 0, 0], gamma=1.0, lam=1.0)
    assert adv.tolist() == [1 + 2 - 10, 2 - 20, 3 + 4 + 50 - 30, 4 + 50 - 40]
    adv, _ = gae(R4, V4, truncated=[0, 1, 0, 0], gamma=1.0, lam=1.0)
    assert adv.tolist() == [1 + 2 + 30 - 10, 2 + 30 - 20, 3 + 4 + 50 - 30, 4 + 50 - 40]
    # Terminated wins when both flags are set.
    both, _ = gae(R4, V4, [0, 1, 0, 0], [0, 1, 0, 0], gamma=1.0, lam=1.0)
    assert both.tolist() == [-7.0, -18.0, 27.0, 14.0]


def test_nstep_cut_at_terminated_and_truncated():
    y = nstep_targets(R4, V4, terminated=[0, 1, 0, 0], gamma=1.0, n=3)
    assert y.tolist() == [1 + 2, 2, 3 + 4 + 50, 4 + 50]
    y = nstep_targets(R4, V4, truncated=[0, 1, 0, 0], gamma=1.0, n=3)
    assert y.tolist() == [1 + 2 + 30, 2 + 30, 3 + 4 + 50, 4 + 50]
    y = nstep_targets(R4, V4, gamma=0.5, n=2)  # no end: windows of 2, last one of 1
    assert y.tolist() == [1 + 1 + 7.5, 2 + 1.5 + 10, 3 + 2 + 12.5, 4 + 25]  # r + .5 r' + .25 V''


def test_mc_and_td_cut_mid_rollout():
    assert mc_targets(R4, gamma=0.5, dones=[0, 1, 0, 0]).tolist() == [2.0, 2.0, 5.0, 4.0]
    assert td_targets(R4, V4, [0, 1, 0, 0], gamma=0.5).tolist() == [11.0, 2.0, 23.0, 29.0]
    assert td_errors(R4, V4, [0, 1, 0, 0], gamma=0.5).tolist() == [1.0, -18.0, -7.0, -11.0]


def test_compute_gae_dones_are_terminations():
    dones = [0, 1, 0, 0]
    close(compute_gae(f64(R4), f64(V4), dones, 0.9, 0.8), ref_gae(R4, V4, dones, [0] * 4, 0.9, 0.8))


# ---------------------------------------------------------------- autoreset (gymnasium NEXT_STEP)


def test_autoreset_mask_semantics():
    term = [0, 1, 0, 0, 0]
    trunc = [0, 0, 0, 1, 0]
    assert autoreset_mask(term, trunc).tolist() == [True, True, False, True, False]
    assert autoreset_mask(term, trunc, prev_done=True).tolist() == [False, True, False, True, False]
    assert autoreset_mask(term, None).tolist() == [True, True, False, True, True]
    m = autoreset_mask([[0, 1], [1, 0], [0, 0]], [[0, 0], [0, 0], [0, 1]], prev_done=[1, 0])
    assert m.dtype == torch.bool
    assert m.tolist() == [[False, True], [True, False], [False, True]]
    assert autoreset_mask(np.zeros((2, 3)), np.zeros((2, 3)), prev_done=1).tolist() == [
        [False] * 3,
        [True] * 3,
    ]


def test_autoreset_mask_matches_gymnasium_next_step():
    gym = pytest.importorskip("gymnasium")
    from gymnasium.wrappers import TimeLimit

    envs = gym.make_vec(
        "CartPole-v1", num_envs=3, vectorization_mode="sync", wrappers=[lambda e: TimeLimit(e, 4)]
    )
    envs.reset(seed=0)
    envs.action_space.seed(0)
    steps = [envs.step(envs.action_space.sample()) for _ in range(12)]
    envs.close()
    rewards = np.stack([s[1] for s in steps])
    term = np.stack([s[2] for s in steps])
    trunc = np.stack([s[3] for s in steps])
    valid = autoreset_mask(term, trunc).numpy()
    assert (~valid).any()
    # The step after an episode end is the dummy reset step: reward 0 and no flags.
    assert (rewards[~valid] == 0).all() and not term[~valid].any() and not trunc[~valid].any()
    assert (rewards[valid] == 1).all()


# ---------------------------------------------------------------- inputs, dtypes, errors


def test_accepts_lists_numpy_tensors():
    r, v, d = [1, 2, 3], [0.5, 1.5, 2.5, 3.5], [0, 1, 0]
    expected = ref_gae(r, v, d, [0] * 3, 0.9, 0.7)
    converters = {
        list: torch.float64,  # Python numbers are doubles
        torch.tensor: torch.float32,
        np.array: torch.float64,  # a float64 array keeps its dtype
        lambda x: np.array(x, dtype=np.float32): torch.float32,
    }
    for conv, dtype in converters.items():
        adv, _ = gae(conv(r), conv(v), conv(d), gamma=0.9, lam=0.7)
        assert adv.dtype == dtype
        close(adv, expected, tol=1e-5)
    bool_flags = gae(r, v, np.array(d, dtype=bool), gamma=0.9, lam=0.7)[0]
    close(bool_flags, expected, tol=1e-5)


def test_float64_preserved():
    r64, v64 = np.array([1.0, 2.0]), np.array([0.1, 0.2, 0.3])
    results = [
        gae(r64, v64)[0],
        gae(r64, v64)[1],
        compute_gae(r64, v64, [0, 0]),
        td_errors(r64, v64),
        td_targets(torch.from_numpy(r64), torch.from_numpy(v64)),
        nstep_targets(r64, v64, n=2),
        mc_targets(r64),
        discounted_return(r64),
    ]
    assert all(x.dtype == torch.float64 for x in results)
    for fn in (mc_targets, discounted_return):
        assert fn([1, 2]).dtype == torch.float64  # Python numbers are doubles
        assert fn(torch.tensor([1, 2])).dtype == torch.float32  # integer tensors: torch's default
    assert td_targets([1, 2], [1, 2, 3]).dtype == torch.float64


def test_shapes():
    r, v = torch.zeros(7, 3), torch.zeros(8, 3)
    assert gae(r, v)[0].shape == (7, 3) and gae(r, v)[1].shape == (7, 3)
    for fn in (td_errors, td_targets, nstep_targets):
        assert fn(r, v).shape == (7, 3)
    assert mc_targets(r).shape == (7, 3)
    assert gae([], [2.0])[0].shape == (0,)


VALUES_1D = r"values must have shape \[T\+1\] = \[4\] to match rewards \[3\], got "
VALUES_2D = r"values must have shape \[T\+1, N\] = \[4, 2\] to match rewards \[3, 2\], got "
GAMMA = r"gamma must be a number in \[0, 1\], got "
ERRORS = [
    (lambda: gae([1, 1, 1], [1, 2, 3]), VALUES_1D + r"\[3\]"),
    (lambda: td_errors([1, 1, 1], [1, 2, 3, 4, 5]), VALUES_1D + r"\[5\]"),
    (lambda: gae(torch.zeros(3, 2), torch.zeros(3, 2)), VALUES_2D + r"\[3, 2\]"),
    (lambda: nstep_targets(torch.zeros(3, 2), torch.zeros(4)), VALUES_2D + r"\[4\]"),
    (lambda: mc_targets(torch.zeros(2, 2, 2)), r"rewards must have shape \[T\] or \[T, N\], got \[2, 2, 2\]"),
    (lambda: discounted_return(3.0), r"rewards must have shape \[T\] or \[T, N\], got \[\]"),
    (
        lambda: gae([1, 1], [1, 1, 1], terminated=[0, 0, 0]),
        r"terminated must have shape \[T\] = \[2\] to match rewards \[2\], got \[3\]",
    ),
    (
        lambda: gae(torch.zeros(2, 3), torch.zeros(3, 3), truncated=torch.zeros(2)),
        r"truncated must have shape \[T, N\] = \[2, 3\] to match rewards \[2, 3\], got \[2\]",
    ),
    (lambda: mc_targets([1, 2], dones=[0]), r"dones must have shape \[T\] = \[2\]"),
    (lambda: compute_gae([1], [1, 2], [0.5]), r"terminated must hold only 0/1"),
    (lambda: gae([1], [1, 2], gamma=1.5), GAMMA + "1.5"),
    (lambda: td_targets([1], [1, 2], gamma=-0.1), GAMMA + "-0.1"),
    (lambda: mc_targets([1], gamma=float("nan")), GAMMA + "nan"),
    (lambda: discounted_return([1], gamma="0.9"), GAMMA + "'0.9'"),
    (lambda: gae([1], [1, 2], lam=1.01), r"lam must be a number in \[0, 1\], got 1.01"),
    (lambda: nstep_targets([1], [1, 2], n=0), r"n must be an integer >= 1, got 0"),
    (lambda: nstep_targets([1], [1, 2], n=2.0), r"n must be an integer >= 1, got 2.0"),
    (lambda: nstep_targets([1], [1, 2], n=True), r"n must be an integer >= 1, got True"),
    (
        lambda: autoreset_mask([[0, 0]], [[0, 0]], prev_done=[0, 0, 0]),
        r"prev_done must have shape \[\] or \[N\] = \[2\], got \[3\]",
    ),
    (lambda: autoreset_mask([0, 0], [0, 0], prev_done=[0, 0]), r"prev_done must have shape \[\], got \[2\]"),
    (lambda: autoreset_mask([0, 0], [0, 0, 0]), r"truncated must have shape \[T\] = \[2\]"),
    (lambda: gae([[1], [1, 2]], [1, 2]), r"rewards must be a list, NumPy array or tensor of numbers"),
]


@pytest.mark.parametrize("call, match", ERRORS)
def test_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# ---------------------------------------------------------------- properties (hypothesis)

_num = st.floats(-10, 10, allow_nan=False, width=64)
_coef = st.floats(0, 1)


@st.composite
def rollouts(draw, max_T=10, max_N=4):
    """(rewards [T, N], values [T+1, N], terminated, truncated) as float64 / bool NumPy arrays."""
    T, N = draw(st.integers(1, max_T)), draw(st.integers(1, max_N))
    flag = st.sampled_from([False] * 4 + [True])  # episode ends about one step in five
    return (
        draw(hnp.arrays(np.float64, (T, N), elements=_num)),
        draw(hnp.arrays(np.float64, (T + 1, N), elements=_num)),
        draw(hnp.arrays(bool, (T, N), elements=flag)),
        draw(hnp.arrays(bool, (T, N), elements=flag)),
    )


def columns(r, v, term, trunc):
    for j in range(r.shape[1]):
        yield r[:, j].tolist(), v[:, j].tolist(), term[:, j].tolist(), trunc[:, j].tolist()


fast = settings(max_examples=40, deadline=None)


@fast
@given(rollouts(), _coef, _coef)
def test_gae_matches_reference_per_column(ro, gamma, lam):
    r, v, term, trunc = ro
    adv, ret = gae(r, v, term, trunc, gamma, lam)
    assert adv.shape == r.shape and adv.dtype == torch.float64
    for j, (rj, vj, tj, uj) in enumerate(columns(*ro)):
        expected = ref_gae(rj, vj, tj, uj, gamma, lam)
        close(adv[:, j], expected)
        close(ret[:, j], np.add(expected, vj[:-1]))
        close(gae(rj, vj, tj, uj, gamma, lam)[0], expected, tol=1e-4)  # [T] list path


@fast
@given(rollouts(), _coef, st.integers(1, 12))
def test_nstep_matches_reference_per_column(ro, gamma, n):
    r, v, term, trunc = ro
    y = nstep_targets(r, v, term, trunc, gamma, n)
    for j, (rj, vj, tj, uj) in enumerate(columns(*ro)):
        expected = ref_nstep(rj, vj, tj, uj, gamma, n)
        close(y[:, j], expected)
        close(nstep_targets(f64(rj), f64(vj), tj, uj, gamma, n), expected)


@fast
@given(rollouts(), _coef)
def test_mc_td_match_reference_per_column(ro, gamma):
    r, v, term, trunc = ro
    done = term | trunc
    g, d = mc_targets(r, gamma, done), td_errors(r, v, term, gamma)
    for j, (rj, vj, tj, uj) in enumerate(columns(*ro)):
        close(g[:, j], ref_mc(rj, gamma, np.logical_or(tj, uj)))
        close(d[:, j], ref_td_errors(rj, vj, tj, gamma))
        close(discounted_return(f64(rj), gamma), ref_mc(rj, gamma, [0] * len(rj))[0])


@fast
@given(rollouts(), _coef)
def test_lam0_is_td_error_and_nstep1_is_td_target(ro, gamma):
    r, v, term, trunc = ro
    close(gae(r, v, term, trunc, gamma, 0.0)[0], td_errors(r, v, term, gamma))
    close(nstep_targets(r, v, term, trunc, gamma, 1), td_targets(r, v, term, gamma))


@fast
@given(rollouts(), _coef)
def test_lam1_is_bootstrapped_mc_minus_value(ro, gamma):
    r, v, term, trunc = ro
    T = r.shape[0]
    adv, ret = gae(r, v, term, trunc, gamma, 1.0)
    mc_bootstrapped = np.stack([ref_nstep(*col, gamma, T) for col in columns(*ro)], axis=1)
    close(adv, mc_bootstrapped - v[:-1])
    close(ret, nstep_targets(r, v, term, trunc, gamma, n=T))  # lambda-return = longest n-step
    close(ret, nstep_targets(r, v, term, trunc, gamma, n=T + 7))
    # No episode end: reward-to-go of [r_0, ..., r_{T-1}, V_T], the bootstrap as a last reward.
    with_bootstrap = mc_targets(np.concatenate([r, v[-1:]]), gamma)[:-1]
    close(gae(r, v, gamma=gamma, lam=1.0)[0], with_bootstrap - torch.from_numpy(v[:-1]))
    close(nstep_targets(r, v, gamma=gamma, n=T), with_bootstrap)


@fast
@given(rollouts(), _coef, _coef)
def test_gae_is_lambda_mixture_of_nstep_advantages(ro, gamma, lam):
    r, v, term, trunc = ro
    T = r.shape[0]
    no_end = np.zeros_like(term)
    for flags in ((term, trunc), (no_end, no_end)):  # with episode ends, then with none (L_t = T-t)
        L = np.array([steps_to_end(tj, uj) for tj, uj in zip(flags[0].T.tolist(), flags[1].T.tolist())]).T
        adv = {n: nstep_targets(r, v, *flags, gamma, n).numpy() - v[:-1] for n in range(1, T + 1)}
        mix = np.zeros_like(r)
        for t, j in np.ndindex(r.shape):
            Lt = L[t, j]
            mix[t, j] = sum((1 - lam) * lam ** (n - 1) * adv[n][t, j] for n in range(1, Lt))
            mix[t, j] += lam ** (Lt - 1) * adv[Lt][t, j]  # the tail weight, on the longest n
        close(gae(r, v, *flags, gamma, lam)[0], mix, tol=1e-8)


@fast
@given(rollouts(), _coef, _coef, st.integers(1, 6), st.data())
def test_nothing_after_an_episode_end_flows_back(ro, gamma, lam, n, data):
    r, v, term, trunc = ro
    T = r.shape[0]
    t = data.draw(st.integers(0, T - 1))
    term, trunc = term.copy(), trunc.copy()
    truncated_here = data.draw(st.booleans())
    (trunc if truncated_here else term)[t] = True
    r2, v2 = r.copy(), v.copy()
    r2[t + 1 :] += 100.0
    v2[t + 2 :] -= 100.0  # values after the bootstrap value of step t
    if not truncated_here:
        v2[t + 1] += 100.0  # terminated: V after step t is not used at all
    a, a2 = gae(r, v, term, trunc, gamma, lam), gae(r2, v2, term, trunc, gamma, lam)
    close(a[0][: t + 1], a2[0][: t + 1])
    y, y2 = nstep_targets(r, v, term, trunc, gamma, n), nstep_targets(r2, v2, term, trunc, gamma, n)
    close(y[: t + 1], y2[: t + 1])
    close(mc_targets(r, gamma, term | trunc)[: t + 1], mc_targets(r2, gamma, term | trunc)[: t + 1])


@fast
@given(rollouts(max_T=8), st.booleans())
def test_autoreset_mask_is_done_shifted(ro, prev):
    _, _, term, trunc = ro
    valid = autoreset_mask(term, trunc, prev_done=prev).numpy()
    done = term | trunc
    assert valid[0].tolist() == [not prev] * term.shape[1]
    assert (valid[1:] == ~done[:-1]).all()
    for j in range(term.shape[1]):  # [T, N] agrees with N separate [T] calls
        assert (autoreset_mask(term[:, j], trunc[:, j], prev).numpy() == valid[:, j]).all()


def test_geometric_weights_sum_to_one():
    # The finite-horizon weights used above: (1-lam) sum_{n<L} lam^(n-1) + lam^(L-1) = 1.
    for lam in (0.0, 0.3, 0.95, 1.0):
        for L in (1, 2, 7):
            head = sum((1 - lam) * lam ** (n - 1) for n in range(1, L))
            assert math.isclose(head + lam ** (L - 1), 1.0)


def test_gradients_flow_through_values():
    values = torch.linspace(0, 1, 6, requires_grad=True)
    rewards, trunc = torch.ones(5), torch.tensor([0, 0, 1, 0, 0])
    for target in (
        gae(rewards, values, truncated=trunc)[1],
        nstep_targets(rewards, values, n=3),
        td_targets(rewards, values),
    ):
        (grad,) = torch.autograd.grad(target.sum(), values)
        assert grad.abs().sum() > 0
