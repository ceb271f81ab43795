"""Tests for acbook.symbolic: the GAE derivation, symbolically and on numbers.

Expected values are hand arithmetic (the lecture's exercise) or plain loops written here.
"""

import numpy as np
import pytest
import sympy as sp

from acbook.symbolic import (
    gae_sum,
    infinite_coefficient,
    lambda_mixture,
    mixture_residuals,
    nstep_advantage,
    sequence_symbols,
    td_error,
    telescoping_residuals,
)


@pytest.mark.parametrize("K", [1, 2, 5])
def test_nstep_advantage_telescopes(K):
    assert telescoping_residuals(K) == [0] * K


@pytest.mark.parametrize("K", [1, 2, 3, 6])
def test_mixture_equals_discounted_sum_of_td_errors(K):
    assert mixture_residuals(K) == [0] * K


def test_mixture_weights_sum_to_one():
    gamma, lam, r, V = sequence_symbols(4)
    # All rewards 0, V_0 = -1 and every other V = 0: each n-step advantage is 1, so the mixture is
    # the sum of its weights.
    sub = {x: 0 for x in (*r, *V[1:])} | {V[0]: -1}
    assert sp.simplify(lambda_mixture(r, V, gamma, lam).subs(sub) - 1) == 0


def test_infinite_coefficient_is_gamma_lam_to_the_l():
    coef, l, gamma, lam = infinite_coefficient()
    assert sp.simplify(coef - (gamma * lam) ** l) == 0
    assert coef.subs({l: 3, gamma: sp.Rational(1, 2), lam: sp.Rational(1, 3)}) == sp.Rational(1, 216)


def test_lecture_exercise_by_hand():
    r, V = [1.0, 1.0, 1.0], [5.0, 6.0, 7.0, 8.0]
    # deltas 1.94, 1.93, 1.92; A_2 = 1.92, A_1 = 1.93 + 0.9405 * 1.92, A_0 = 1.94 + 0.9405 * A_1
    a1 = 1.93 + 0.9405 * 1.92
    expected = [1.94 + 0.9405 * a1, a1, 1.92]
    for t in range(3):
        assert lambda_mixture(r, V, 0.99, 0.95, t) == pytest.approx(expected[t], abs=1e-12)
        assert gae_sum(r, V, 0.99, 0.95, t) == pytest.approx(expected[t], abs=1e-12)
    assert expected[0] == pytest.approx(5.45348228, abs=1e-8)


def test_boundaries_on_random_numbers():
    rng = np.random.default_rng(0)
    r, V = rng.normal(size=7), np.append(rng.normal(size=7), 0.0)  # V_K = 0: terminated
    for t in range(7):
        assert lambda_mixture(r, V, 0.9, 0.0, t) == pytest.approx(r[t] + 0.9 * V[t + 1] - V[t], abs=1e-12)
        mc = sum(0.9**k * r[t + k] for k in range(7 - t))
        assert lambda_mixture(r, V, 0.9, 1.0, t) == pytest.approx(mc - V[t], abs=1e-12)


def test_mixture_matches_backward_recursion():
    rng = np.random.default_rng(1)
    r, V = rng.normal(size=9), rng.normal(size=10)
    a, out = 0.0, [0.0] * 9
    for t in reversed(range(9)):
        a = r[t] + 0.97 * V[t + 1] - V[t] + 0.97 * 0.8 * a
        out[t] = a
    assert [lambda_mixture(r, V, 0.97, 0.8, t) for t in range(9)] == pytest.approx(out, abs=1e-12)


def test_td_error_and_nstep_edges():
    r, V = [1.0, 2.0], [0.5, 1.5, 3.0]
    assert td_error(r, V, 0.5, 1) == 2.0 + 1.5 - 1.5
    assert nstep_advantage(r, V, 0.5, 2) == 1.0 + 0.5 * 2.0 + 0.25 * 3.0 - 0.5


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="one longer"):
        lambda_mixture([1.0, 2.0], [0.0, 1.0], 0.9, 0.5)
    with pytest.raises(ValueError, match="n must be in 1..2"):
        nstep_advantage([1.0, 2.0], [0.0, 1.0, 2.0], 0.9, 3)
    with pytest.raises(ValueError, match="t=2"):
        gae_sum([1.0, 2.0], [0.0, 1.0, 2.0], 0.9, 0.5, t=2)
