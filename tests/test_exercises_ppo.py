"""acbook.exercises_ppo: each checker passes the right answer and rejects known-wrong ones, naming
the case that shows the mistake (chapter 9's exercises)."""

import math

import pytest
import torch

from acbook.exercises_ppo import (Passed, WrongAnswer, check_clip_fraction, check_clip_objective,
                                  check_visitation)


# ---------------------------------------------------------------- the clip objective


def clip_right(ratio, adv, clip_eps):
    return torch.minimum(ratio * adv, ratio.clamp(1 - clip_eps, 1 + clip_eps) * adv)


def test_clip_objective_accepts_the_right_answer():
    result = check_clip_objective(clip_right)
    assert isinstance(result, Passed) and result.cases == 10
    assert "right on all 10 hidden cases" in repr(result)


@pytest.mark.parametrize("wrong, case", [
    # max instead of min: wrong first where the clipped term is the smaller one
    (lambda w, a, e: torch.maximum(w * a, w.clamp(1 - e, 1 + e) * a), "above 1 + ε, Â = +2"),
    # the clipped term alone: misses the pull-back case
    (lambda w, a, e: w.clamp(1 - e, 1 + e) * a, "above 1 + ε, Â = −2"),
    # the advantage clipped instead of the ratio
    (lambda w, a, e: torch.minimum(w * a, w * a.clamp(1 - e, 1 + e)), "inside [0.8, 1.2], Â = +2"),
    # Spinning Up's g with the signs swapped
    (lambda w, a, e: torch.minimum(w * a, torch.where(a >= 0, (1 - e) * a, (1 + e) * a)),
     "inside [0.8, 1.2], Â = +2"),
    # ε fixed at 0.2 whatever was passed
    (lambda w, a, e: clip_right(w, a, 0.2), "ε = 0.1"),
])
def test_clip_objective_rejects_wrong_answers(wrong, case):
    with pytest.raises(WrongAnswer, match="wrong on the case") as err:
        check_clip_objective(wrong)
    assert case in str(err.value)


def test_clip_objective_rejects_a_mean_and_a_crash():
    with pytest.raises(WrongAnswer, match=r"expected shape \[1\], got \[\]"):
        check_clip_objective(lambda w, a, e: clip_right(w, a, e).mean())

    def broken(w, a, e):
        raise NotImplementedError("todo")

    with pytest.raises(WrongAnswer, match="raised NotImplementedError: todo"):
        check_clip_objective(broken)
    with pytest.raises(WrongAnswer, match="pass your function itself"):
        check_clip_objective(clip_right(torch.ones(1), torch.ones(1), 0.2))


def test_clip_objective_names_the_batch_shape_case():
    def flattens(w, a, e):
        return clip_right(w, a, e).reshape(-1)

    with pytest.raises(WrongAnswer, match=r"\[T, N\].*expected shape \[6, 4\], got \[24\]"):
        check_clip_objective(flattens)


# ---------------------------------------------------------------- discounted visitation


def visitation_right(P_pi, rho0, gamma):
    S = P_pi.shape[0]
    return (1 - gamma) * torch.linalg.solve(torch.eye(S, dtype=P_pi.dtype) - gamma * P_pi.T, rho0)


def test_visitation_accepts_the_right_answer_and_a_power_series():
    assert check_visitation(visitation_right).cases == 6

    def series(P_pi, rho0, gamma):
        x, total = rho0.clone(), torch.zeros_like(rho0)
        for t in range(5000):
            total += gamma ** t * x
            x = x @ P_pi
        return (1 - gamma) * total

    check_visitation(series)


@pytest.mark.parametrize("wrong, case", [
    # P_π instead of its transpose: the mass flows backwards along the cycle
    (lambda P, r, g: (1 - g) * torch.linalg.solve(torch.eye(P.shape[0], dtype=P.dtype) - g * P, r),
     "3-state cycle"),
    # the (1 − γ) normalization forgotten
    (lambda P, r, g: torch.linalg.solve(torch.eye(P.shape[0], dtype=P.dtype) - g * P.T, r), "3-state cycle"),
    # the sum started at t = 1 (off by one step)
    (lambda P, r, g: (1 - g) * torch.linalg.solve(torch.eye(P.shape[0], dtype=P.dtype) - g * P.T, r @ P),
     "3-state cycle"),
    # the undiscounted stationary distribution (right only for one state)
    (lambda P, r, g: torch.linalg.matrix_power(P.T, 200) @ r, "3-state cycle"),
])
def test_visitation_rejects_wrong_answers(wrong, case):
    with pytest.raises(WrongAnswer, match="discounted visitation: wrong on the case") as err:
        check_visitation(wrong)
    assert case in str(err.value)


def test_visitation_off_by_one_is_caught_where_gamma_is_zero():
    # a variant that is right at t = 0 on the cycle: powers of γ shifted only for γ = 0
    def shifted_when_zero(P, r, g):
        if g == 0:
            return r @ P
        return visitation_right(P, r, g)

    with pytest.raises(WrongAnswer, match="γ = 0: d is the start distribution"):
        check_visitation(shifted_when_zero)


# ---------------------------------------------------------------- clip fraction from the KL


def phi(x):
    return 0.5 * math.erfc(-x / math.sqrt(2))


def fraction_right(kl, eps):
    if kl == 0:
        return 0.0
    sd = math.sqrt(2 * kl)
    return 1 - phi((math.log(1 + eps) + kl) / sd) + phi((math.log(1 - eps) + kl) / sd)


def test_clip_fraction_accepts_the_right_answer():
    assert check_clip_fraction(fraction_right).cases == 6


@pytest.mark.parametrize("wrong, case", [
    # only the upper tail
    (lambda kl, e: 1 - phi((math.log(1 + e) + kl) / math.sqrt(2 * kl)), "KL = 0.01, ε = 0.2"),
    # variance KL instead of 2 KL
    (lambda kl, e: 1 - phi((math.log(1 + e) + kl) / math.sqrt(kl)) + phi((math.log(1 - e) + kl) / math.sqrt(kl)),
     "KL = 0.01, ε = 0.2"),
    # the mean of log w taken as 0
    (lambda kl, e: 1 - phi(math.log(1 + e) / math.sqrt(2 * kl)) + phi(math.log(1 - e) / math.sqrt(2 * kl)),
     "KL = 0.01, ε = 0.2"),
    # ±ε on the log scale instead of log(1 ± ε)
    (lambda kl, e: 1 - phi((e + kl) / math.sqrt(2 * kl)) + phi((-e + kl) / math.sqrt(2 * kl)), "KL = 0.01, ε = 0.2"),
])
def test_clip_fraction_rejects_wrong_answers(wrong, case):
    with pytest.raises(WrongAnswer, match="wrong on the case") as err:
        check_clip_fraction(wrong)
    assert case in str(err.value)


def test_clip_fraction_at_zero_kl_must_not_crash():
    def no_zero_case(kl, e):
        sd = math.sqrt(2 * kl)
        return 1 - phi((math.log(1 + e) + kl) / sd) + phi((math.log(1 - e) + kl) / sd)

    with pytest.raises(WrongAnswer, match=r"'KL = 0 \(the same policy\)' your function raised ZeroDivisionError"):
        check_clip_fraction(no_zero_case)
