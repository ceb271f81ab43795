"""Long noisy-reward chains, sampled reward by reward. See chapter 7.

The chain is deterministic: step k is always followed by step k+1, so all randomness is in the
rewards, r_k = means[k] + sigma * z_k with independent standard normal z_k. Chapter 7 needs 1000-step
episodes by the hundred thousand; drawing the rewards directly and reducing them to discounted
returns chunk by chunk keeps that in memory. (Chains and hallways with random transitions, as
finite MDPs, are in :mod:`acbook.chains`.) Samples are float64, time first (``[T, N]``), as in
:mod:`acbook.returns`, and reproducible from ``seed``.
"""

from __future__ import annotations

import numbers

import torch

from acbook.returns import discounted_return

__all__ = ["noisy_rewards", "sampled_returns"]


def _means(means) -> torch.Tensor:
    m = torch.as_tensor(means, dtype=torch.float64)
    if m.dim() != 1 or m.shape[0] == 0:
        raise ValueError(f"means must be a non-empty 1-D sequence (one mean reward per step), got shape {list(m.shape)}")
    return m


def _check(sigma, num):
    if not isinstance(sigma, numbers.Real) or sigma < 0:
        raise ValueError(f"sigma must be a number >= 0, got {sigma!r}")
    if isinstance(num, bool) or not isinstance(num, numbers.Integral) or num < 1:
        raise ValueError(f"num must be an integer >= 1, got {num!r}")


def noisy_rewards(means, sigma: float, num: int, *, seed: int) -> torch.Tensor:
    """``num`` reward sequences of the chain, ``[T, num]``: column i is one episode."""
    m = _means(means)
    _check(sigma, num)
    g = torch.Generator().manual_seed(seed)
    return m[:, None] + sigma * torch.randn(m.shape[0], num, generator=g, dtype=torch.float64)


def sampled_returns(means, sigma: float, num: int, *, gamma: float, seed: int, chunk: int = 2048) -> torch.Tensor:
    """Discounted returns G_0 of ``num`` sampled episodes, ``[num]``, drawn ``chunk`` episodes at a
    time so long chains fit in memory (the draws depend on ``chunk``, not only on ``seed``)."""
    m = _means(means)
    _check(sigma, num)
    g = torch.Generator().manual_seed(seed)
    out = []
    for start in range(0, num, chunk):
        k = min(chunk, num - start)
        r = m[:, None] + sigma * torch.randn(m.shape[0], k, generator=g, dtype=torch.float64)
        out.append(discounted_return(r, gamma))
    return torch.cat(out)
