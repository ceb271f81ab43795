"""The replay buffer: every past transition, stored once, sampled uniformly. See chapter 10.

Layout. ``N`` environments step in lockstep, so the buffer is a ring of ``L = capacity // N``
time slots, each holding one step of every environment. Slot ``i`` of environment ``n`` stores
the observation the step started from (``obs[i, n]``), its action, reward and the two episode-end
flags. The next observation is not stored a second time: it is ``obs[i + 1, n]``, the observation
the following step starts from. Each float32 observation is therefore stored once, and the
observation stream of every environment is kept exactly as the environment returned it.

Episode ends, under gymnasium 1.x's default ``AutoresetMode.NEXT_STEP`` (see
:mod:`acbook.returns`, :func:`acbook.returns.autoreset_mask`):

- The step that ends an episode returns the real final observation. It goes into the next slot,
  so the ending transition's ``next_obs`` is the true final observation: a truncated transition
  bootstraps from it, a terminated one carries ``terminated = True`` and the target ignores it.
- The step after that is the reset step: its action is ignored, its reward is 0, and it goes
  from the final observation to the first observation of the next episode. It occupies its slot
  (that slot's observation is the final observation the previous transition needs) but is marked
  invalid and never sampled. So ``len(buffer)`` (valid transitions) can be a little below the
  number of slots in use: by one per finished episode.

Writing ahead. When step ``t`` is added its next observation is written into slot ``t + 1`` at
once, so the newest transition can be sampled. In a full ring that slot was the oldest one: it
is marked invalid at the same moment, so a sample never pairs an observation with a next
observation from an overwritten slot or from another episode.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from acbook.validation import integer
from acbook.validation import shape as _shape

__all__ = ["ReplayBuffer", "Transitions"]

_ARRAYS = ("obs", "actions", "rewards", "terminated", "truncated", "valid")


@dataclass(frozen=True)
class Transitions:
    """A minibatch of ``B`` transitions (s, a, r, s', terminated). See chapter 10.

    obs, next_obs: ``[B, *obs_shape]`` float32. actions: ``[B, *act_shape]``. rewards: ``[B]``
    float32. terminated: ``[B]`` bool: True where s' is terminal (the target must not bootstrap
    from it); a transition cut by a time limit has ``terminated = False`` and its true final
    observation as ``next_obs``, so the target bootstraps from it.
    """

    obs: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor

    def __len__(self) -> int:
        return self.rewards.shape[0]


def _draw_valid(valid: torch.Tensor, batch_size: int, generator: torch.Generator, empty: bool) -> torch.Tensor:
    """``batch_size`` indices drawn uniformly from the True cells of ``valid`` (rejection sampling)."""
    used, picked, have = valid.numel(), [], 0
    while have < batch_size:
        cand = torch.randint(used, (2 * batch_size,), generator=generator, device=generator.device)
        cand = cand[valid[cand.to(valid.device)].to(cand.device)]
        if cand.numel() == 0 and (empty or not bool(valid.any())):
            raise ValueError("ReplayBuffer.sample: the buffer holds no valid transition yet")
        picked.append(cand)
        have += cand.numel()
    return torch.cat(picked)[:batch_size]


class ReplayBuffer:
    """Preallocated ring of transitions from ``num_envs`` lockstepped environments. See chapter 10.

    ``capacity`` is the number of (slot, environment) cells, rounded down to a multiple of
    ``num_envs``. The learner's loop is ``next_obs, r, term, trunc, _ = envs.step(a);
    buffer.add(obs, a, r, next_obs, term, trunc); obs = next_obs``: ``obs`` of each call must be
    ``next_obs`` of the previous one. ``sample(batch_size, generator)`` draws uniformly, with
    replacement, from the valid transitions, using only the caller's ``torch.Generator``.
    ``checked`` (default): ``add`` checks shapes and that ``obs`` continues, ``sample`` its
    arguments; a learner whose loop guarantees both builds it with ``checked=False``.
    """

    def __init__(self, capacity: int, num_envs: int, obs_shape: Sequence[int], act_shape: Sequence[int] = (),
                 *, act_dtype: torch.dtype = torch.float32, device: str | torch.device = "cpu", checked: bool = True):
        integer(capacity, "ReplayBuffer: capacity", low=2)
        self.num_envs = integer(num_envs, "ReplayBuffer: num_envs", low=1)
        self.slots = int(capacity) // self.num_envs  # L: time slots in the ring
        if self.slots < 2:
            raise ValueError(f"ReplayBuffer: capacity {capacity} gives {self.slots} slot(s) per environment "
                             f"for num_envs = {num_envs}; need at least 2 (capacity >= 2 * num_envs)")
        self.capacity = self.slots * self.num_envs
        self.obs_shape, self.act_shape = tuple(int(d) for d in obs_shape), tuple(int(d) for d in act_shape)
        self.device, self.checked = torch.device(device), bool(checked)
        L, N, dev = self.slots, self.num_envs, self.device
        self.obs = torch.zeros((L, N, *self.obs_shape), dtype=torch.float32, device=dev)
        self.actions = torch.zeros((L, N, *self.act_shape), dtype=act_dtype, device=dev)
        self.rewards = torch.zeros((L, N), dtype=torch.float32, device=dev)
        self.terminated = torch.zeros((L, N), dtype=torch.bool, device=dev)
        self.truncated = torch.zeros((L, N), dtype=torch.bool, device=dev)
        self.valid = torch.zeros((L, N), dtype=torch.bool, device=dev)  # slot holds a real transition
        self.pos, self.steps = 0, 0  # the slot the next add writes; adds so far (one step of every env)
        self.prev_done = torch.zeros(N, dtype=torch.bool, device=dev)  # did the last step end an episode?
        self._count = 0  # valid cells, kept up to date by add (len() without a pass over the storage)

    def add(self, obs, actions, rewards, next_obs, terminated, truncated) -> None:
        """Store one step of every environment (arrays or tensors with a leading ``num_envs`` axis).

        Where the previous step ended an episode this step is gymnasium's reset step: it is kept
        out of the samples (see the module docstring).
        """
        N = self.num_envs
        obs = self._as(obs, "obs", (N, *self.obs_shape), torch.float32)
        next_obs = self._as(next_obs, "next_obs", (N, *self.obs_shape), torch.float32)
        actions = self._as(actions, "actions", (N, *self.act_shape), self.actions.dtype)
        rewards = self._as(rewards, "rewards", (N,), torch.float32)
        term = self._as(terminated, "terminated", (N,), torch.bool)
        trunc = self._as(truncated, "truncated", (N,), torch.bool)
        i, j = self.pos, (self.pos + 1) % self.slots
        if self.steps == 0:
            self.obs[i] = obs
        elif self.checked and not torch.equal(self.obs[i], obs):
            raise ValueError("ReplayBuffer.add: obs differs from next_obs of the previous add; pass "
                             "obs = next_obs from one step to the next (one buffer per stream of steps)")
        self.actions[i], self.rewards[i] = actions, rewards
        self.terminated[i], self.truncated[i] = term, trunc
        self.obs[j] = next_obs  # write ahead; slot j's old transition has lost its observation
        self._mark_valid(i, j)  # slot i by the autoreset mask, slot j invalid
        self.prev_done = term | trunc
        self.pos, self.steps = j, self.steps + 1

    def _as(self, x, name: str, shape: tuple, dtype) -> torch.Tensor:
        t = torch.as_tensor(x, device=self.device)
        if self.checked and tuple(t.shape) != shape:
            raise ValueError(f"ReplayBuffer.add: {name} must have shape {_shape(shape)} ([num_envs, ...]), "
                             f"got {_shape(t.shape)}")
        return t.to(dtype)

    def _mark_valid(self, i: int, j: int) -> None:
        """Slot ``i`` holds a real transition unless the previous step ended an episode (then it is
        gymnasium's reset step); slot ``j``, written ahead, is not one yet. Keeps ``_count``."""
        overwritten = int(self.valid[i].sum() + self.valid[j].sum())
        self.valid[i] = ~self.prev_done
        self.valid[j] = False
        self._count += int(self.valid[i].sum()) - overwritten

    def __len__(self) -> int:
        """The number of valid (sampleable) transitions."""
        return self._count

    def sample(self, batch_size: int, generator: torch.Generator) -> Transitions:
        """``batch_size`` transitions drawn uniformly with replacement from the valid ones.

        Cells are drawn uniformly from the slots in use and invalid ones rejected, so the result
        depends only on the buffer's contents and ``generator``'s state.
        """
        if self.checked:
            integer(batch_size, "ReplayBuffer.sample: batch_size", low=1)
            if not isinstance(generator, torch.Generator):
                raise TypeError("ReplayBuffer.sample: pass the learner's torch.Generator (the buffer has no RNG of its own)")
        used = min(self.steps + 1, self.slots) * self.num_envs  # cells ever written
        idx = _draw_valid(self.valid.reshape(-1)[:used], batch_size, generator, self.steps == 0).to(self.device)
        nxt = (idx + self.num_envs) % (self.slots * self.num_envs)  # same environment, next slot
        flat_obs = self.obs.reshape(-1, *self.obs_shape)
        return Transitions(
            obs=flat_obs.index_select(0, idx),
            actions=self.actions.reshape(-1, *self.act_shape).index_select(0, idx),
            rewards=self.rewards.reshape(-1).index_select(0, idx),
            next_obs=flat_obs.index_select(0, nxt),
            terminated=self.terminated.reshape(-1).index_select(0, idx),
        )

    def arrays(self) -> dict[str, torch.Tensor]:
        """The storage tensors by name (the large part of a checkpoint, not copies), which the
        runner writes and reads back in place (:mod:`acbook.experiments.run.checkpoint`)."""
        return {name: getattr(self, name) for name in _ARRAYS}

    def state_dict(self) -> dict:
        """The small state: layout, ring position, step count, last episode ends. No storage."""
        return {"slots": self.slots, "num_envs": self.num_envs, "obs_shape": list(self.obs_shape),
                "act_shape": list(self.act_shape), "act_dtype": str(self.actions.dtype).removeprefix("torch."),
                "pos": self.pos, "steps": self.steps, "prev_done": self.prev_done.tolist()}

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned, once :meth:`arrays` were read back in place;
        the layout must match this buffer's (checked before anything changes)."""
        self.pos, self.steps, prev = _checked(state, self.state_dict())
        self.prev_done = torch.tensor(prev, dtype=torch.bool, device=self.device)
        self._count = int(self.valid.sum())  # the storage was read in place before


def _checked(state: dict, mine: dict) -> tuple[int, int, list]:
    """(pos, steps, prev_done) of a buffer's ``state``, after checking it against the layout of the
    buffer's own state ``mine``."""
    for key in ("slots", "num_envs", "obs_shape", "act_shape", "act_dtype"):
        if key not in state:
            raise ValueError(f"ReplayBuffer.load_state_dict: missing key {key!r}")
        if state[key] != mine[key]:
            raise ValueError(f"ReplayBuffer.load_state_dict: {key} is {state[key]!r} in the checkpoint "
                             f"but {mine[key]!r} in this buffer")
    pos, steps, prev = state.get("pos"), state.get("steps"), state.get("prev_done")
    if not (isinstance(pos, int) and 0 <= pos < mine["slots"] and isinstance(steps, int) and steps >= 0):
        raise ValueError(f"ReplayBuffer.load_state_dict: pos must be in [0, {mine['slots']}) and steps >= 0, "
                         f"got pos={pos!r}, steps={steps!r}")
    if not (isinstance(prev, list) and len(prev) == mine["num_envs"]):
        raise ValueError(f"ReplayBuffer.load_state_dict: prev_done must be a list of {mine['num_envs']} flags")
    return pos, steps, prev
