"""The GAE derivation as code: n-step advantages, their lambda-mixture and the sum of TD errors.
See chapter 6, the GAE derivation.

The definitions are written once, with plain ``+``, ``*`` and ``**``, so the same function works on
sympy symbols (the derivation, checked symbolically) and on floats or NumPy arrays (checked
numerically against :func:`acbook.returns.gae`). They follow the lecture's notation for one episode
segment with rewards r_0..r_{K-1} and values V_0..V_K (V_K is the bootstrap value: 0 if the
episode terminated there). Plain loops, no recursion: they are the independent reference, not a
fast implementation. Needs sympy (the ``book`` extra).
"""

from __future__ import annotations

import sympy as sp

__all__ = [
    "td_error",
    "nstep_advantage",
    "lambda_mixture",
    "gae_sum",
    "sequence_symbols",
    "telescoping_residuals",
    "mixture_residuals",
    "infinite_coefficient",
]


def _horizon(rewards, values, t: int) -> int:
    K = len(rewards) - t
    if len(values) != len(rewards) + 1:
        raise ValueError(f"values must be one longer than rewards: got {len(values)} and {len(rewards)}")
    if K < 1:
        raise ValueError(f"t={t} must be below the number of rewards {len(rewards)}")
    return K


def td_error(rewards, values, gamma, t: int):
    """delta_t = r_t + gamma V_{t+1} - V_t."""
    return rewards[t] + gamma * values[t + 1] - values[t]


def nstep_advantage(rewards, values, gamma, n: int, t: int = 0):
    """A^(n)_t = sum_{l<n} gamma^l r_{t+l} + gamma^n V_{t+n} - V_t (needs t + n <= len(rewards))."""
    K = _horizon(rewards, values, t)
    if not 1 <= n <= K:
        raise ValueError(f"n must be in 1..{K} for t={t} and {len(rewards)} rewards, got {n}")
    return sum(gamma**l * rewards[t + l] for l in range(n)) + gamma**n * values[t + n] - values[t]


def lambda_mixture(rewards, values, gamma, lam, t: int = 0):
    """GAE by its definition on a finite segment: the lambda-weighted mixture of n-step advantages,

    (1 - lam) sum_{n=1}^{K-1} lam^(n-1) A^(n)_t + lam^(K-1) A^(K)_t,  K = len(rewards) - t.

    The longest advantage takes the tail weight sum_{n>=K} (1 - lam) lam^(n-1) = lam^(K-1) of the
    infinite mixture, so the weights sum to 1.
    """
    K = _horizon(rewards, values, t)
    head = sum((1 - lam) * lam ** (n - 1) * nstep_advantage(rewards, values, gamma, n, t) for n in range(1, K))
    return head + lam ** (K - 1) * nstep_advantage(rewards, values, gamma, K, t)


def gae_sum(rewards, values, gamma, lam, t: int = 0):
    """sum_{l<K} (gamma lam)^l delta_{t+l}, K = len(rewards) - t: the closed form of the mixture."""
    K = _horizon(rewards, values, t)
    return sum((gamma * lam) ** l * td_error(rewards, values, gamma, t + l) for l in range(K))


def sequence_symbols(K: int):
    """Symbols for a segment of K steps: (gamma, lam, rewards r_0..r_{K-1}, values V_0..V_K)."""
    gamma, lam = sp.symbols("gamma lambda", positive=True)
    rewards = sp.symbols(f"r_0:{K}")
    values = sp.symbols(f"V_0:{K + 1}")
    return gamma, lam, rewards, values


def telescoping_residuals(K: int) -> list:
    """A^(n)_0 - sum_{l<n} gamma^l delta_l, expanded, for n = 1..K: all zero if the sum telescopes."""
    gamma, _, r, V = sequence_symbols(K)
    return [
        sp.expand(nstep_advantage(r, V, gamma, n) - sum(gamma**l * td_error(r, V, gamma, l) for l in range(n)))
        for n in range(1, K + 1)
    ]


def mixture_residuals(K: int) -> list:
    """lambda_mixture - gae_sum, expanded, at every start t of a K-step segment: all zero if the
    sums swap to the coefficient (gamma lam)^l."""
    gamma, lam, r, V = sequence_symbols(K)
    return [sp.expand(lambda_mixture(r, V, gamma, lam, t) - gae_sum(r, V, gamma, lam, t)) for t in range(K)]


def infinite_coefficient():
    """(coefficient, l, gamma, lam): the weight of delta_{t+l} in the infinite mixture,
    (1 - lam) gamma^l sum_{n=l+1}^oo lam^(n-1), summed by sympy for 0 < lam < 1 and simplified."""
    gamma, lam = sp.symbols("gamma lambda", positive=True)
    l = sp.Symbol("l", integer=True, nonnegative=True)
    n = sp.Symbol("n", integer=True, positive=True)
    tail = sp.refine(sp.Sum(lam ** (n - 1), (n, l + 1, sp.oo)).doit(), sp.Q.lt(lam, 1))
    return sp.simplify((1 - lam) * gamma**l * tail), l, gamma, lam
