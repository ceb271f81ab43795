"""Vector environments for the learners (gymnasium 1.x, ``AutoresetMode.NEXT_STEP``). See chapter 8.

Wrapper stack, inside out: ``SyncVectorEnv``/``AsyncVectorEnv`` of ``gymnasium.make(id,
max_episode_steps=...)`` -> ``RecordEpisodeStatistics`` (so episode returns are in the raw reward)
-> ``NormalizeObservation`` -> ``NormalizeReward``. With NEXT_STEP autoreset the step after an
episode end is a reset transition (action ignored, reward 0); mask it with
:func:`acbook.returns.autoreset_mask`.

Snapshots (:func:`env_state` / :func:`restore_env_state`): a sync vector env is pickled whole,
wrappers and sub-environments included, so a resumed run continues bit-exactly (checked for
classic control and MuJoCo). gymnasium's ``EzPickle`` would rebuild an env from its constructor
arguments and lose the episode in progress, so the snapshot pickles its ``__dict__`` instead
(MuJoCo's ``MjData`` pickles exactly). An async vector env lives in worker processes and cannot be
pickled: its snapshot keeps only the normalization statistics, and restoring it resets the workers
with a fresh seed, so episodes in progress are lost and the run is no longer bit-exact.
"""

from __future__ import annotations

import copy
import functools
import io
import pickle
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import EzPickle
from gymnasium.wrappers.vector import NormalizeObservation, NormalizeReward, RecordEpisodeStatistics

__all__ = [
    "make_vector_env",
    "find_wrapper",
    "copy_obs_normalization",
    "env_state",
    "restore_env_state",
    "quiet_mujoco",
]

_SETTOTALMASS = r".*settotalmass.*"


def _mujoco_warning(msg: str) -> None:
    category = DeprecationWarning if "deprecated" in msg else RuntimeWarning
    warnings.warn(f"MuJoCo: {msg.strip()}", category, stacklevel=2)


def quiet_mujoco() -> None:
    """Route MuJoCo's C warnings into Python ``warnings`` and ignore the harmless ``settotalmass`` one.

    MuJoCo prints its compiler deprecation for HalfCheetah's ``settotalmass`` straight to stderr;
    as a Python warning it can be filtered by message like any other. A callback someone else
    installed is left alone.
    """
    warnings.filterwarnings("ignore", message=_SETTOTALMASS)
    try:
        import mujoco
    except ImportError:  # pragma: no cover - mujoco is a dependency
        return
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_mujoco_warning)


def _make_single(env_id: str, max_episode_steps: int | None) -> gym.Env:
    quiet_mujoco()  # again here: async workers are separate processes
    kwargs = {} if max_episode_steps is None else {"max_episode_steps": int(max_episode_steps)}
    return gym.make(env_id, **kwargs)


def make_vector_env(env_spec, seed: int, *, num_envs: int | None = None, vectorization: str | None = None,
                    normalize_obs: bool | None = None, normalize_reward: bool | None = None,
                    gamma: float = 0.99) -> gym.vector.VectorEnv:
    """Build the vector env that ``env_spec`` (``spec.env``) describes; keyword arguments override it.

    ``gamma`` is the discount of NormalizeReward's running return. The action space is seeded
    with ``seed``; the caller resets once with ``env.reset(seed=seed)`` (sub-env i gets seed+i).
    """
    quiet_mujoco()
    n = int(env_spec.num_envs if num_envs is None else num_envs)
    if n < 1:
        raise ValueError(f"env.num_envs must be >= 1, got {n}")
    mode = env_spec.vectorization if vectorization is None else vectorization
    fns = [functools.partial(_make_single, env_spec.id, env_spec.max_episode_steps) for _ in range(n)]
    if mode == "sync":
        env = gym.vector.SyncVectorEnv(fns)
    elif mode == "async":
        env = gym.vector.AsyncVectorEnv(fns)
    else:
        raise ValueError(f"env.vectorization: expected 'sync' or 'async', got {mode!r}")
    env = RecordEpisodeStatistics(env)
    if env_spec.normalize_obs if normalize_obs is None else normalize_obs:
        env = NormalizeObservation(env)
    if env_spec.normalize_reward if normalize_reward is None else normalize_reward:
        env = NormalizeReward(env, gamma=gamma)
    env.action_space.seed(seed)
    return env


def find_wrapper(env: gym.vector.VectorEnv, cls: type) -> Any | None:
    """The outermost wrapper of type ``cls`` in ``env``'s stack, or None."""
    while env is not None:
        if isinstance(env, cls):
            return env
        env = getattr(env, "env", None)
    return None


def copy_obs_normalization(src: gym.vector.VectorEnv, dst: gym.vector.VectorEnv, *, freeze: bool = True) -> None:
    """Give ``dst`` a copy of ``src``'s observation statistics (frozen by default, as for evaluation)."""
    s, d = find_wrapper(src, NormalizeObservation), find_wrapper(dst, NormalizeObservation)
    if (s is None) != (d is None):
        raise ValueError("copy_obs_normalization: only one of the two envs normalizes observations")
    if s is not None:
        d.obs_rms = copy.deepcopy(s.obs_rms)
        d.update_running_mean = not freeze


# ---------------------------------------------------------------- snapshots


def _new(cls):
    return cls.__new__(cls)


def _set_dict(obj, state):
    obj.__dict__.update(state)


class _EnvPickler(pickle.Pickler):
    """Pickles EzPickle envs by their ``__dict__`` (their state), not by constructor arguments."""

    def reducer_override(self, obj):
        if isinstance(obj, EzPickle) and not isinstance(obj, type):
            return _new, (type(obj),), dict(obj.__dict__), None, None, _set_dict
        return NotImplemented


def _is_sync(env: gym.vector.VectorEnv) -> bool:
    return isinstance(env.unwrapped, gym.vector.SyncVectorEnv)


def env_state(env: gym.vector.VectorEnv) -> dict:
    """A snapshot of ``env``: the whole pickled stack if sync, else its normalization statistics."""
    if _is_sync(env):
        buf = io.BytesIO()
        _EnvPickler(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(env)
        return {"kind": "pickle", "bytes": buf.getvalue()}
    obs = find_wrapper(env, NormalizeObservation)
    rew = find_wrapper(env, NormalizeReward)
    return {"kind": "stats", "obs_rms": copy.deepcopy(obs.obs_rms) if obs else None,
            "return_rms": copy.deepcopy(rew.return_rms) if rew else None}


def restore_env_state(env: gym.vector.VectorEnv, state: dict, *, seed: int) -> tuple[gym.vector.VectorEnv, np.ndarray | None]:
    """Apply a snapshot of :func:`env_state`; returns ``(env, obs)``.

    ``"pickle"``: ``env`` is closed and replaced by the unpickled one, ``obs`` is None (the caller
    restores its own copy of the current observation). ``"stats"`` (async): the statistics are
    copied in and ``env`` is reset with ``seed``; ``obs`` is the new first observation.
    """
    if state["kind"] == "pickle":
        env.close()
        return pickle.loads(state["bytes"]), None
    if state["kind"] != "stats":
        raise ValueError(f"restore_env_state: unknown snapshot kind {state['kind']!r}")
    obs_w, rew_w = find_wrapper(env, NormalizeObservation), find_wrapper(env, NormalizeReward)
    if state["obs_rms"] is not None and obs_w is not None:
        obs_w.obs_rms = copy.deepcopy(state["obs_rms"])
    if state["return_rms"] is not None and rew_w is not None:
        rew_w.return_rms = copy.deepcopy(state["return_rms"])
    obs, _ = env.reset(seed=seed)
    return env, obs
