"""Trust regions computed exactly: the performance-difference lemma, the surrogate L_π(π'), TRPO's
lower bound, the natural gradient, and PPO's clip as a pessimistic bound. See chapter 9.

Tabular functions take a :class:`~acbook.tabular.FiniteMDP` with γ < 1, two ``[S, A]`` policies
(``pi`` the old one, whose advantages A^π are known; ``pi_new`` the candidate π') and a start
distribution ``rho0`` [S]. They are float64 and differentiable in ``pi_new``. The one-state
functions (Fisher, natural gradient) use the shapes of :mod:`acbook.baselines`: ``probs`` [A],
``scores`` [A, P] (row a = ∇_θ log π_θ(a)), ``q`` [A].
"""

from __future__ import annotations

import math
import numbers

import torch

from acbook.baselines import _inputs
from acbook.tabular import FiniteMDP, _policy, _tensor, advantages, discounted_visitation, expected_return

__all__ = [
    "performance_difference", "surrogate", "kl_per_state", "max_kl", "max_tv", "trpo_coefficient",
    "trpo_bound", "fisher_matrix", "natural_gradient", "clip_g", "adaptive_kl_coef",
    "gaussian_clip_fraction",
]


def _discounted(mdp: FiniteMDP) -> float:
    if not mdp.gamma < 1.0:
        raise ValueError("trust-region quantities need gamma < 1 (they scale with 1 / (1 − γ))")
    return mdp.gamma


# ---------------------------------------------------------------- the surrogate and its error


def performance_difference(mdp: FiniteMDP, pi, pi_new, rho0) -> torch.Tensor:
    """1/(1 − γ) · E_{s ~ d^π', a ~ π'}[A^π(s, a)]: by the lemma, exactly J(π') − J(π). See chapter 9.

    The states are visited by the *new* policy π'; the advantages are the *old* policy's.
    """
    gamma = _discounted(mdp)
    d_new = discounted_visitation(mdp, pi_new, rho0)
    adv = advantages(mdp, pi).detach()
    return d_new @ (_policy(mdp, pi_new) * adv).sum(-1) / (1.0 - gamma)


def surrogate(mdp: FiniteMDP, pi, pi_new, rho0) -> torch.Tensor:
    """L_π(π') = J(π) + 1/(1 − γ) · E_{s ~ d^π, a ~ π'}[A^π(s, a)]. See chapter 9.

    The performance-difference lemma with the old policy's visitation d^π in place of d^π': what
    a batch collected by π can estimate (with importance weights on the actions only). It equals
    J(π') to first order around π' = π: same value, same gradient.
    """
    gamma = _discounted(mdp)
    d_old = discounted_visitation(mdp, pi, rho0).detach()
    adv = advantages(mdp, pi).detach()
    j_old = expected_return(mdp, pi, rho0).detach()
    return j_old + d_old @ (_policy(mdp, pi_new) * adv).sum(-1) / (1.0 - gamma)


def kl_per_state(pi, pi_new) -> torch.Tensor:
    """[S]: KL(π(·|s) ‖ π'(·|s)), old policy first as in TRPO (terms with π(a|s) = 0 add 0)."""
    pi, pi_new = _tensor(pi, "pi"), _tensor(pi_new, "pi_new")
    if pi.shape != pi_new.shape or pi.dim() != 2:
        raise ValueError(f"pi and pi_new must be [S, A] policies of one shape, got {list(pi.shape)} "
                         f"and {list(pi_new.shape)}")
    return (torch.special.xlogy(pi, pi) - torch.special.xlogy(pi, pi_new)).sum(-1)


def max_kl(pi, pi_new) -> torch.Tensor:
    """max_s KL(π(·|s) ‖ π'(·|s)): the D_KL^max of TRPO's bound."""
    return kl_per_state(pi, pi_new).max()


def max_tv(pi, pi_new) -> torch.Tensor:
    """max_s ½ Σ_a |π(a|s) − π'(a|s)|: the total-variation distance α of TRPO's Theorem 1."""
    pi, pi_new = _tensor(pi, "pi"), _tensor(pi_new, "pi_new")
    return 0.5 * (pi - pi_new).abs().sum(-1).max()


def trpo_coefficient(mdp: FiniteMDP, pi) -> torch.Tensor:
    """C = 4 ε γ / (1 − γ)², ε = max_{s,a} |A^π(s, a)|: the penalty of TRPO's bound. See chapter 9.

    J(π') ≥ L_π(π') − C α² ≥ L_π(π') − C · max_s KL(π ‖ π'), α = :func:`max_tv` (α² ≤ KL by
    Pinsker's inequality). The proof bounds |J(π') − L_π(π')| ≤ C α², so the error of the surrogate
    is second order in the distance between the policies.
    """
    gamma = _discounted(mdp)
    eps = advantages(mdp, pi).abs().max()
    return 4.0 * eps * gamma / (1.0 - gamma) ** 2


def trpo_bound(mdp: FiniteMDP, pi, pi_new, rho0) -> torch.Tensor:
    """L_π(π') − C · max_s KL(π ‖ π'): TRPO's lower bound on J(π'). See chapter 9."""
    return surrogate(mdp, pi, pi_new, rho0) - trpo_coefficient(mdp, pi) * max_kl(pi, pi_new)


# ---------------------------------------------------------------- the natural gradient


def fisher_matrix(probs, scores) -> torch.Tensor:
    """F = E_{a ~ π}[∇ log π(a) ∇ log π(a)ᵀ] = Σ_a π(a) s_a s_aᵀ, exactly: [P, P]. See chapter 9.

    It is also the Hessian at Δθ = 0 of KL(π_θ ‖ π_θ+Δθ): KL ≈ ½ Δθᵀ F Δθ for small steps.
    """
    probs, scores, _ = _inputs(probs, scores, torch.zeros(len(probs), dtype=torch.float64))
    return scores.T @ (probs[:, None] * scores)


def natural_gradient(probs, scores, q) -> tuple[torch.Tensor, torch.Tensor]:
    """(F⁻¹ g, g) for J = Σ_a π(a) q(a): the natural and the vanilla gradient, [P] each. See chapter 9.

    g = Σ_a π(a) ∇ log π(a) q(a). The natural gradient is the steepest ascent direction when the
    step is measured by ½ Δθᵀ F Δθ ≈ KL instead of |Δθ|², and it does not depend on how the policy
    is parametrized (a change of variables θ = h(φ) maps it to itself). F must be invertible:
    P parameters that move the distribution in P independent ways.
    """
    probs, scores, q = _inputs(probs, scores, q)
    g = scores.T @ (probs * q)
    return torch.linalg.solve(fisher_matrix(probs, scores), g), g


# ---------------------------------------------------------------- PPO's clip and KL penalty


def clip_g(adv, clip_eps: float) -> torch.Tensor:
    """Spinning Up's g(ε, Â) = (1 + ε) Â if Â ≥ 0, else (1 − ε) Â (elementwise). See chapter 9.

    PPO's per-sample objective min(w Â, clip(w, 1 − ε, 1 + ε) Â) equals min(w Â, g(ε, Â)).
    """
    adv = torch.as_tensor(adv)
    return torch.where(adv >= 0, (1.0 + clip_eps) * adv, (1.0 - clip_eps) * adv)


def adaptive_kl_coef(beta: float, kl: float, kl_target: float) -> float:
    """PPO's adaptive KL penalty: the β for the next update after one that ended at ``kl``.

    β / 2 if kl < kl_target / 1.5, 2 β if kl > 1.5 · kl_target, else unchanged (Schulman et al.
    2017, section 4; the paper notes that 1.5 and 2 were chosen heuristically and matter little).
    See chapter 9.
    """
    for name, x in (("beta", beta), ("kl", kl), ("kl_target", kl_target)):
        if isinstance(x, bool) or not isinstance(x, numbers.Real) or not x >= 0:
            raise ValueError(f"adaptive_kl_coef: {name} must be a number >= 0, got {x!r}")
    if kl < kl_target / 1.5:
        return beta / 2
    if kl > 1.5 * kl_target:
        return beta * 2
    return float(beta)


def _normal_cdf(x: float) -> float:
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


def gaussian_clip_fraction(kl: float, clip_eps: float) -> float:
    """P(|w − 1| > ε) under the old policy when log w ~ N(−kl, 2 kl). See chapter 9.

    Exact when the new Gaussian policy is the old one with its mean moved and its covariance kept
    (in any dimension): then log w = (linear in a) is Gaussian with mean −KL(old ‖ new) and
    variance 2 KL. With a changed σ as well it is an approximation. ``kl`` = 0 gives 0.
    """
    for name, x in (("kl", kl), ("clip_eps", clip_eps)):
        if isinstance(x, bool) or not isinstance(x, numbers.Real):
            raise ValueError(f"gaussian_clip_fraction: {name} must be a number, got {x!r}")
    if not kl >= 0 or not clip_eps > 0:
        raise ValueError(f"gaussian_clip_fraction: need kl >= 0 and clip_eps > 0, got {kl!r}, {clip_eps!r}")
    if kl == 0:
        return 0.0
    sd = math.sqrt(2.0 * kl)
    above = 1.0 - _normal_cdf((math.log1p(clip_eps) + kl) / sd)
    below = _normal_cdf((math.log1p(-clip_eps) + kl) / sd) if clip_eps < 1 else 0.0
    return above + below
