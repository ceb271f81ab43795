"""A deterministic, checkpointable stand-in for acbook.learners.a2c.ActorCritic (runner tests).

It follows the learner contract without envs or networks: each update draws rewards from a
numpy Generator and moves a torch parameter with a torch Generator, so a resumed run is
equal to an uninterrupted one only if both RNG states travel in the checkpoint.

Test knobs (class attributes, or environment variables, read when a learner is built):
  nan_at  / ACBOOK_FAKE_NAN_AT  : raise FloatingPointError at this update
  sleep   / ACBOOK_FAKE_SLEEP   : seconds to sleep in each update (to kill a run mid-way)
"""

from __future__ import annotations

import os
import time

import numpy as np
import torch


class FakeLearner:
    nan_at: int | None = None
    sleep: float = 0.0
    closed = 0

    def __init__(self, spec, seed: int):
        self.spec, self.seed = spec, seed
        # the environment, read when a learner is built (a test may set it for one in-process command)
        if os.environ.get("ACBOOK_FAKE_NAN_AT"):
            self.nan_at = int(os.environ["ACBOOK_FAKE_NAN_AT"])
        if float(os.environ.get("ACBOOK_FAKE_SLEEP", "0")):
            self.sleep = float(os.environ["ACBOOK_FAKE_SLEEP"])
        self.n_envs, self.T = spec.env.num_envs, spec.algo.rollout_steps
        self.rng = np.random.default_rng(seed)
        self.gen = torch.Generator().manual_seed(seed)
        self.theta = torch.zeros(3)
        self.ep_ret = np.zeros(self.n_envs)
        self.ep_len = np.zeros(self.n_envs, dtype=np.int64)
        self.episodes: list[dict] = []
        self.env_steps = 0
        self.updates = 0

    def update(self) -> dict[str, float]:
        if self.sleep:
            time.sleep(self.sleep)
        rewards = self.rng.normal(1.0 + 0.01 * self.updates, 1.0, size=(self.T, self.n_envs))
        ends = self.rng.random((self.T, self.n_envs)) < 0.1
        step = torch.randn(3, generator=self.gen) * self.spec.algo.actor_lr
        loss = float((self.theta + step).pow(2).sum())
        if self.nan_at is not None and self.updates + 1 >= self.nan_at:
            raise FloatingPointError(f"update {self.updates + 1}: critic loss is nan")
        for t in range(self.T):
            self.env_steps += self.n_envs
            self.ep_ret += rewards[t]
            self.ep_len += 1
            for i in np.flatnonzero(ends[t]):
                self.episodes.append({"env_step": self.env_steps, "return": float(self.ep_ret[i]),
                                      "length": int(self.ep_len[i])})
                self.ep_ret[i], self.ep_len[i] = 0.0, 0
        self.theta += step
        self.updates += 1
        return {"actor_loss": loss, "critic_loss": float(rewards.var()), "entropy": float(rewards.mean())}

    def pop_episodes(self) -> list[dict]:
        out, self.episodes = self.episodes, []
        return out

    def evaluate(self, episodes: int, deterministic: bool) -> list[float]:
        rng = np.random.default_rng([self.seed, self.env_steps])  # leaves training RNG untouched
        return [float(x) for x in rng.normal(self.updates * 0.1, 1.0, size=episodes)]

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state, "gen": self.gen.get_state(),
                "theta": self.theta.clone(), "ep_ret": self.ep_ret.copy(), "ep_len": self.ep_len.copy(),
                "episodes": list(self.episodes), "env_steps": self.env_steps, "updates": self.updates}

    def load_state_dict(self, d: dict) -> None:
        self.rng.bit_generator.state = d["rng"]
        self.gen.set_state(d["gen"])
        self.theta = d["theta"].clone()
        self.ep_ret, self.ep_len = d["ep_ret"].copy(), d["ep_len"].copy()
        self.episodes = list(d["episodes"])
        self.env_steps, self.updates = d["env_steps"], d["updates"]

    def close(self) -> None:
        type(self).closed += 1
