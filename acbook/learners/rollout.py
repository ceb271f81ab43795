"""Experience from a vector env: the env loop every learner shares and the on-policy ``Rollout``.

:class:`EnvLoop` owns the training vector env, its current observation and the episode log, and
steps it with actions from the learner. gymnasium 1.x resets a finished sub-env on the *next*
``step`` (NEXT_STEP autoreset): that step ignores the action, returns the first observation of
the new episode and reward 0, and is no transition of the MDP. ``EnvLoop.step`` returns the
``valid`` mask that is False exactly there (:func:`acbook.returns.autoreset_mask`). See chapters
6 and 8.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from acbook import envs as _envs
from acbook.learners.episodes import EpisodeLog

__all__ = ["EnvLoop", "Rollout", "Step"]


@dataclass
class Step:
    """One vector-env step. ``obs`` [N, *obs] is the observation *after* the step (the reset one
    where a sub-env was reset); rewards, terminated, truncated, valid are [N]."""

    obs: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    valid: torch.Tensor


@dataclass
class Rollout:
    """T steps of N envs collected by one policy (chapter 8's batch). Shapes:

    - ``obs`` [T+1, N, *obs_shape]: ``obs[t]`` is s_t, ``obs[T]`` the state after the last step;
    - ``actions`` [T, N, *act_shape]: as sampled (unclipped; the env got them clipped);
    - ``log_probs`` [T, N]: log π(a_t|s_t) under the collecting policy;
    - ``rewards``, ``terminated``, ``truncated``, ``mask`` [T, N]; ``mask`` is False at NEXT_STEP
      autoreset dummy steps, which no loss, target or statistic may use.
    """

    obs: torch.Tensor
    actions: torch.Tensor
    log_probs: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    mask: torch.Tensor

    @property
    def states(self) -> torch.Tensor:
        """s_0 … s_{T−1}, [T, N, *obs_shape]: the states the actions were taken in."""
        return self.obs[:-1]


class EnvLoop:
    """The training vector env with its current observation, episode log and step count."""

    def __init__(self, env_spec, seed: int, *, gamma: float, device: torch.device):
        self.env = _envs.make_vector_env(env_spec, seed, gamma=gamma)
        self.num_envs, self.device, self.env_steps = self.env.num_envs, device, 0
        obs, _ = self.env.reset(seed=seed)
        self.obs = torch.as_tensor(obs, dtype=torch.float32, device=device)
        self.prev_done = torch.zeros(self.num_envs, dtype=torch.bool)
        self.episodes = EpisodeLog()
        space = self.env.single_action_space
        self.discrete = not hasattr(space, "low")
        self._low, self._high = getattr(space, "low", None), getattr(space, "high", None)

    def env_action(self, a: torch.Tensor) -> np.ndarray:
        """What the env gets: discrete as is, continuous clipped to the bounds (log π keeps a)."""
        a = a.cpu().numpy()
        return a if self.discrete else np.clip(a, self._low, self._high)

    def step(self, actions: torch.Tensor) -> Step:
        o, r, te, tr, info = self.env.step(self.env_action(actions))
        self.env_steps += self.num_envs
        self.episodes.record(info, self.env_steps)
        te, tr = torch.as_tensor(te), torch.as_tensor(tr)
        valid = ~self.prev_done
        self.prev_done = te | tr
        self.obs = torch.as_tensor(o, dtype=torch.float32, device=self.device)
        return Step(self.obs, torch.as_tensor(r, dtype=torch.float32), te, tr, valid)

    def collect(self, policy: Callable, steps: int, generator: torch.Generator) -> Rollout:
        """``steps`` steps of every env with actions sampled from ``policy(obs)`` (a distribution).

        One torch thread while collecting, whatever ``train.threads`` gives the learning phase: a
        forward pass on N states gains nothing from more, and EnvPool's threads need the cores."""
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            return self._collect(policy, steps, generator)
        finally:
            torch.set_num_threads(threads)

    def _collect(self, policy: Callable, steps: int, generator: torch.Generator) -> Rollout:
        """The loop of :meth:`collect`: what :meth:`step` does, with each step's results written
        straight into the rollout's arrays (numpy, converted once at the end)."""
        T, N, dev = steps, self.num_envs, self.device
        obs = torch.empty((T + 1, *self.obs.shape), device=dev)
        obs[0] = self.obs
        log_probs, actions = torch.empty(T, N, device=dev), None
        rewards = np.empty((T, N), dtype=np.float32)
        terminated, truncated, valid = (np.empty((T, N), dtype=bool) for _ in range(3))
        prev_done = self.prev_done.numpy().copy()
        with torch.no_grad():
            for t in range(T):
                dist = policy(obs[t])
                a = dist.sample(generator)
                log_probs[t] = dist.log_prob(a)
                if actions is None:
                    actions = torch.empty((T, *a.shape), dtype=a.dtype, device=dev)
                actions[t] = a
                o, r, te, tr, info = self.env.step(self.env_action(a))
                self.env_steps += N
                self.episodes.record(info, self.env_steps)
                rewards[t], terminated[t], truncated[t] = r, te, tr
                np.logical_not(prev_done, out=valid[t])
                np.logical_or(te, tr, out=prev_done)
                obs[t + 1] = torch.as_tensor(o, dtype=torch.float32)
        self.obs, self.prev_done = obs[T].clone(), torch.from_numpy(prev_done)
        as_tensor = functools.partial(torch.as_tensor, device=dev)
        return Rollout(obs, actions, log_probs, as_tensor(rewards), as_tensor(terminated), as_tensor(truncated),
                       as_tensor(valid))

    def state_dict(self) -> dict:
        """Everything a bit-exact resume needs (sync envs; see :mod:`acbook.envs` for EnvPool)."""
        return {"env": _envs.env_state(self.env), "obs": self.obs.cpu(), "prev_done": self.prev_done,
                "env_steps": self.env_steps, "episodes": self.episodes.state_dict()}

    def load_state_dict(self, d: dict, *, seed: int) -> None:
        self.env_steps = d["env_steps"]
        self.episodes.load_state_dict(d["episodes"])
        if d["env"] == {"kind": "replayed"}:   # a handoff rebuilt this env by replaying the run's actions
            obs = None
        else:
            self.env, obs = _envs.restore_env_state(self.env, d["env"], seed=seed + self.env_steps)
        if obs is None:
            self.obs, self.prev_done = d["obs"].to(self.device), d["prev_done"].clone()
        else:  # EnvPool: fresh episodes
            self.obs = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
            self.prev_done = torch.zeros(self.num_envs, dtype=torch.bool)

    def close(self) -> None:
        self.env.close()
