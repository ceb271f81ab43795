"""Vector environments for the learners (gymnasium 1.x, ``AutoresetMode.NEXT_STEP``). See chapter 8.

Wrapper stack, inside out: ``SyncVectorEnv`` of ``gymnasium.make(id,
max_episode_steps=...)`` -> ``RecordEpisodeStatistics`` (so episode returns are in the raw reward)
-> ``NormalizeObservation`` (then clipped to ±``env.clip_obs`` if set) -> ``NormalizeReward``
(then clipped to ±``env.clip_reward`` if set, as CleanRL and SB3's VecNormalize do at 10). With NEXT_STEP autoreset the step after an
episode end is a reset transition (action ignored, reward 0); mask it with
:func:`acbook.returns.autoreset_mask`.

Snapshots (:func:`env_state` / :func:`restore_env_state`): a sync vector env is pickled whole,
wrappers and sub-environments included, so a resumed run continues bit-exactly (checked for
classic control and MuJoCo). gymnasium's ``EzPickle`` would rebuild an env from its constructor
arguments and lose the episode in progress, so the snapshot pickles its ``__dict__`` instead
(MuJoCo's ``MjData`` pickles exactly). A snapshot is unpickled with an allowlist (the registered env classes, the wrapper stack's classes, numpy and
MuJoCo state; :class:`UnsafeSnapshot` names anything else), so one from a results folder someone
sent cannot run code.

EnvPool backend (``env.backend: envpool``, extra ``acbook[fast]``): :class:`EnvPoolVectorEnv` steps
the sub-envs (the evaluation envs too) in EnvPool's C++ threads (``env.threads``) under the same
wrapper stack and the same NEXT_STEP autoreset (checked: the step after an episode end returns a
reset observation with reward 0 and ignores its action). It lives in C++ and cannot be pickled:
its snapshot keeps only the normalization statistics, and restoring it resets the envs with a fresh
seed, so episodes in progress are lost and **resuming an EnvPool run is not bit-exact**. Compared with gymnasium's Humanoid-v5 (tests/test_envpool.py), the observation
layout (348), the reward terms, the health rule, the zero-action episode length and the reset
noise are the same, and these differ:

- physics: EnvPool embeds its own MuJoCo (3.6.0 in envpool 1.2.5; gymnasium here uses the
  ``mujoco`` package, 4.x). Stepped from the same state with the same action, positions,
  velocities and inertias agree to about 1e-5 of their range, contact forces ``cfrc_ext`` to a
  few 1e-4, actuator forces and the ctrl cost exactly, the forward reward to a few 1e-3 and the
  terminations exactly; gymnasium against itself under the same check is exact;
- random streams: sub-env i is seeded with seed+i as in gymnasium, but EnvPool draws its reset
  noise from its own generator, so the same seed gives other initial states;
- ``reset(seed=s)``: EnvPool fixes seeds when the pool is built, so the adapter builds a new pool
  with seed ``s`` (milliseconds) unless the pool is fresh from that seed;
- time limit: where an episode ends by both termination and the time limit on the same step,
  EnvPool reports ``terminated=False``; the adapter sets ``terminated`` again from the health
  reward where the task pays it only while healthy (v5), as gymnasium does;
- info: gymnasium's names for the reward terms (``reward_survive``, ``reward_forward``,
  ``reward_ctrl``, ``reward_contact``), ``x_velocity``/``y_velocity`` and EnvPool's
  ``elapsed_step``; EnvPool's ``x_position``/``y_position`` are not ``qpos[0:2]`` (at reset they
  lie outside qpos's +-0.01 noise, near the mass centre) and are left out;
- the action space is given as gymnasium's float32 Box (EnvPool's is float64 with the same bounds);
- rewards come out of EnvPool rounded to float32 (relative error below 1e-7), then as float64.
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
from gymnasium.wrappers.vector import (NormalizeObservation, NormalizeReward, RecordEpisodeStatistics,
                                       TransformObservation, TransformReward)

__all__ = [
    "make_vector_env",
    "EnvPoolVectorEnv",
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


def _make_single(env_id: str, max_episode_steps: int | None, make_kwargs: dict | None = None) -> gym.Env:
    if not (isinstance(env_id, str) and env_id in gym.registry):   # "module:Env" would import module
        raise ValueError(f"env id {env_id!r} is not in gymnasium's registry")
    kwargs = {} if max_episode_steps is None else {"max_episode_steps": int(max_episode_steps)}
    return gym.make(env_id, **kwargs, **(make_kwargs or {}))


def observation_size(env_id: str) -> int:
    """The flat observation size of ``env_id`` (an older version too, without its "out of date" warning).

    See chapter 11."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*is out of date.*")
        env = _make_single(env_id, None)
    try:
        return int(np.prod(env.observation_space.shape))
    finally:
        env.close()


def make_vector_env(env_spec, seed: int, *, num_envs: int | None = None, vectorization: str | None = None,
                    normalize_obs: bool | None = None, normalize_reward: bool | None = None,
                    gamma: float = 0.99, make_kwargs: dict | None = None) -> gym.vector.VectorEnv:
    """Build the vector env that ``env_spec`` (``spec.env``) describes; keyword arguments override it.

    ``gamma`` is the discount of NormalizeReward's running return. ``make_kwargs`` go to each
    ``gymnasium.make`` (``render_mode``, ``width``, ``height``: :mod:`acbook.render`; gymnasium
    only). The action space is seeded with ``seed``; the caller resets once with
    ``env.reset(seed=seed)`` (sub-env i gets seed+i).
    """
    quiet_mujoco()
    n = int(env_spec.num_envs if num_envs is None else num_envs)
    if n < 1:
        raise ValueError(f"env.num_envs must be >= 1, got {n}")
    backend = getattr(env_spec, "backend", "gymnasium")
    mode = env_spec.vectorization if vectorization is None else vectorization
    if backend == "envpool" and make_kwargs:
        raise ValueError(f"make_vector_env: make_kwargs {sorted(make_kwargs)} need env.backend 'gymnasium'")
    if backend == "envpool":  # env.vectorization does not apply: EnvPool has its own threads
        env = EnvPoolVectorEnv(env_spec.id, n, seed, threads=getattr(env_spec, "threads", 2),
                               max_episode_steps=env_spec.max_episode_steps)
    elif backend != "gymnasium":
        raise ValueError(f"env.backend: expected 'gymnasium' or 'envpool', got {backend!r}")
    elif mode == "sync":
        env = gym.vector.SyncVectorEnv(
            [functools.partial(_make_single, env_spec.id, env_spec.max_episode_steps, make_kwargs) for _ in range(n)])
    else:
        raise ValueError(f"env.vectorization: expected 'sync', got {mode!r}")
    env = RecordEpisodeStatistics(env)
    if env_spec.normalize_obs if normalize_obs is None else normalize_obs:
        env = NormalizeObservation(env)
        env = _clipped_obs(env, getattr(env_spec, "clip_obs", None))
    if env_spec.normalize_reward if normalize_reward is None else normalize_reward:
        env = NormalizeReward(env, gamma=gamma)
        c = getattr(env_spec, "clip_reward", None)
        env = env if c is None else TransformReward(env, _clip(c))
    env.action_space.seed(seed)
    return env


def _clipped_obs(env: gym.vector.VectorEnv, c: float | None) -> gym.vector.VectorEnv:
    """Normalized observations clipped to [−c, c] (``env.clip_obs``; None: unclipped)."""
    if c is None:
        return env
    space = gym.spaces.Box(-float(c), float(c), env.single_observation_space.shape, np.float32)
    return TransformObservation(env, _clip(c), gym.vector.utils.batch_space(space, env.num_envs),
                                single_observation_space=space)


def _clip(c: float) -> functools.partial:
    """x -> clip(x, −c, c), picklable (the snapshots pickle the wrapper stack)."""
    return functools.partial(np.clip, a_min=-float(c), a_max=float(c))


# ---------------------------------------------------------------- EnvPool backend

# EnvPool's names of the MuJoCo reward terms -> gymnasium v5's.
_REWARD_NAMES = {"reward_alive": "reward_survive", "reward_linvel": "reward_forward",
                 "reward_quadctrl": "reward_ctrl", "reward_impact": "reward_contact"}
_INFO_KEPT = ("x_velocity", "y_velocity", "elapsed_step")
_SEEDS = 2**31 - 2**16  # EnvPool's seeds are int32 and sub-env i gets seed + i: seeds are taken modulo this


def _envpool():
    try:
        import envpool
    except ImportError as e:
        raise ImportError("env.backend: 'envpool' needs the envpool package: "
                          "pip install 'acbook[fast]'") from e
    return envpool


def envpool_ids() -> list[str]:
    """The env ids EnvPool can build (empty when envpool is not installed)."""
    try:
        return list(_envpool().list_all_envs())
    except ImportError:
        return []


def _float32_box(space: gym.Space) -> gym.Space:
    """gymnasium's MuJoCo action spaces are float32 Boxes; EnvPool's are float64 ones."""
    if isinstance(space, gym.spaces.Box) and np.issubdtype(space.dtype, np.floating):
        return gym.spaces.Box(space.low.astype(np.float32), space.high.astype(np.float32), dtype=np.float32)
    return space


class EnvPoolVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` EnvPool sub-envs of ``env_id`` behind gymnasium's vector API (NEXT_STEP autoreset).

    Sub-env i is seeded with seed+i (seed taken modulo 2**31 - 2**16: EnvPool's seeds are int32);
    ``threads`` C++ worker threads step them (at most one per sub-env). See this module's docstring for how it differs from gymnasium's envs.
    """

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, env_id: str, num_envs: int, seed: int, *, threads: int = 2,
                 max_episode_steps: int | None = None):
        envpool = _envpool()
        if env_id not in envpool.list_all_envs():
            raise ValueError(f"env.id: {env_id!r} is not an EnvPool env (env.backend: envpool)")
        self.env_id, self.num_envs = env_id, int(num_envs)
        self.threads = max(1, min(int(threads), self.num_envs))
        self._kwargs = {} if max_episode_steps is None else {"max_episode_steps": int(max_episode_steps)}
        self._build(int(seed))
        self.single_observation_space = self._pool.observation_space
        self.single_action_space = _float32_box(self._pool.action_space)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        cfg = self._pool.config
        # v5 tasks pay the health reward only while healthy: it tells termination at the time limit.
        self._health_tells_termination = (cfg.get("terminate_when_unhealthy", False)
                                          and not cfg.get("legacy_healthy_reward", True)
                                          and cfg.get("healthy_reward", 0.0) > 0)

    def _build(self, seed: int) -> None:
        envpool = _envpool()
        if getattr(self, "_pool", None) is not None:
            self._pool.close()
        self._pool = envpool.make_gymnasium(self.env_id, num_envs=self.num_envs, batch_size=self.num_envs,
                                            num_threads=self.threads, seed=seed % _SEEDS, **self._kwargs)
        self._seed, self._fresh = seed, True

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options:
            raise ValueError(f"EnvPoolVectorEnv.reset: options are not supported, got {sorted(options)}")
        if seed is not None and not (self._fresh and int(seed) == self._seed):
            self._build(int(seed))
        self._fresh = False
        obs, info = self._pool.reset()
        order = self._order(info)
        return obs[order], self._info(info, order)

    def step(self, actions):
        self._fresh = False
        obs, reward, terminated, truncated, info = self._pool.step(np.asarray(actions, dtype=np.float64))
        order = self._order(info)
        obs, terminated, truncated = obs[order], terminated[order], truncated[order]
        reward = reward[order].astype(np.float64)  # EnvPool hands out float32; gymnasium float64
        info = self._info(info, order)
        if self._health_tells_termination:
            terminated = terminated | (truncated & (info["reward_survive"] == 0))
        return obs, reward, terminated, truncated, info

    @staticmethod
    def _order(info: dict) -> np.ndarray | slice:
        ids = np.asarray(info["env_id"])
        return slice(None) if np.all(ids[:-1] < ids[1:]) else np.argsort(ids)

    @staticmethod
    def _info(info: dict, order) -> dict:
        out = {_REWARD_NAMES[k]: np.asarray(v)[order] for k, v in info.items() if k in _REWARD_NAMES}
        out.update({k: np.asarray(info[k])[order] for k in _INFO_KEPT if k in info})
        return out

    def close_extras(self, **kwargs) -> None:
        self._pool.close()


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


# What a sync env's snapshot may name besides the env classes of gymnasium's registry: the
# wrappers, spaces and renderer of acbook's wrapper stack, numpy's arrays and generators, MuJoCo's
# model and data, and the functions the stack holds. Nothing else is unpickled (:func:`_loads`).
_SNAPSHOT_GLOBALS = frozenset({
    ("acbook.envs", "_new"), ("acbook.envs", "_set_dict"), ("acbook.envs", "_make_single"),
    ("collections", "deque"), ("functools", "partial"),
    ("gymnasium.envs.mujoco.mujoco_rendering", "MujocoRenderer"), ("gymnasium.envs.registration", "EnvSpec"),
    ("gymnasium.spaces.box", "Box"), ("gymnasium.spaces.discrete", "Discrete"),
    ("gymnasium.spaces.multi_discrete", "MultiDiscrete"),
    ("gymnasium.vector.sync_vector_env", "SyncVectorEnv"), ("gymnasium.vector.vector_env", "AutoresetMode"),
    ("gymnasium.wrappers.common", "OrderEnforcing"), ("gymnasium.wrappers.common", "PassiveEnvChecker"),
    ("gymnasium.wrappers.common", "TimeLimit"), ("gymnasium.wrappers.utils", "RunningMeanStd"),
    ("gymnasium.wrappers.vector.common", "RecordEpisodeStatistics"),
    ("gymnasium.wrappers.vector.stateful_observation", "NormalizeObservation"),
    ("gymnasium.wrappers.vector.stateful_reward", "NormalizeReward"),
    ("gymnasium.wrappers.vector.vectorize_observation", "TransformObservation"),
    ("gymnasium.wrappers.vector.vectorize_reward", "TransformReward"),
    ("mujoco._structs", "MjData"), ("mujoco._structs", "MjModel"),
    ("numpy", "clip"), ("numpy", "dtype"), ("numpy._core.multiarray", "scalar"),
    ("numpy._core.numeric", "_frombuffer"),
    ("numpy.random._pickle", "__bit_generator_ctor"), ("numpy.random._pickle", "__generator_ctor"),
    ("numpy.random._pcg64", "PCG64"),
    ("numpy.random.bit_generator", "SeedSequence"), ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
})


class UnsafeSnapshot(pickle.UnpicklingError):
    """An env snapshot names a class or function that acbook does not unpickle."""


class _SnapshotUnpickler(pickle.Unpickler):
    """Unpickles only ``_SNAPSHOT_GLOBALS`` and the classes that gymnasium's registry names as
    entry points: a snapshot from a results folder someone sent cannot run code. (Python's
    "Restricting Globals"; ``_make_single`` makes only registered ids.)"""

    def find_class(self, module: str, name: str):
        key = (module.replace("numpy.core.", "numpy._core.", 1), name)   # numpy 1.x spells it numpy.core
        if key in _SNAPSHOT_GLOBALS or f"{module}:{name}" in _registered_classes():
            return super().find_class(module, name)
        raise UnsafeSnapshot(f"the env snapshot names {module}.{name}, which acbook does not unpickle "
                             "(only gymnasium's registered envs, acbook's wrappers and spaces, numpy and MuJoCo state)")


def _registered_classes() -> set[str]:
    return {s.entry_point for s in gym.registry.values() if isinstance(s.entry_point, str)}


def _loads(data: bytes):
    return _SnapshotUnpickler(io.BytesIO(data)).load()


def _is_sync(env: gym.vector.VectorEnv) -> bool:
    return isinstance(env.unwrapped, gym.vector.SyncVectorEnv)


def env_state(env: gym.vector.VectorEnv) -> dict:
    """A snapshot of ``env``: the whole pickled stack if sync, else (EnvPool) its normalization
    statistics."""
    if _is_sync(env):
        buf = io.BytesIO()
        _EnvPickler(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(env)
        return {"kind": "pickle", "bytes": buf.getvalue()}
    obs = find_wrapper(env, NormalizeObservation)
    rew = find_wrapper(env, NormalizeReward)
    return {"kind": "stats", "obs_rms": copy.deepcopy(obs.obs_rms) if obs else None,
            "return_rms": copy.deepcopy(rew.return_rms) if rew else None}


def normalization(state: dict) -> tuple[Any, Any]:
    """(observation statistics, return statistics) of an :func:`env_state` snapshot (None where
    the env did not normalize)."""
    if state["kind"] == "stats":
        return copy.deepcopy(state["obs_rms"]), copy.deepcopy(state["return_rms"])
    env = _loads(state["bytes"])
    obs, rew = find_wrapper(env, NormalizeObservation), find_wrapper(env, NormalizeReward)
    out = (obs.obs_rms if obs else None, rew.return_rms if rew else None)
    env.close()
    return out


def set_normalization(env: gym.vector.VectorEnv, obs_rms, return_rms) -> None:
    """Put ``env``'s normalization statistics in place (a warm start, chapter 10)."""
    for cls, attr, value in ((NormalizeObservation, "obs_rms", obs_rms), (NormalizeReward, "return_rms", return_rms)):
        w = find_wrapper(env, cls)
        if (w is None) != (value is None):
            raise ValueError(f"set_normalization: the source and this env disagree on {cls.__name__}")
        if w is not None:
            setattr(w, attr, copy.deepcopy(value))


def restore_env_state(env: gym.vector.VectorEnv, state: dict, *, seed: int) -> tuple[gym.vector.VectorEnv, np.ndarray | None]:
    """Apply a snapshot of :func:`env_state`; returns ``(env, obs)``.

    ``"pickle"``: ``env`` is closed and replaced by the unpickled one, ``obs`` is None (the caller
    restores its own copy of the current observation). ``"stats"`` (EnvPool): the statistics
    are copied in and ``env`` is reset with ``seed``; ``obs`` is the new first observation, and the
    run goes on from fresh episodes (not bit-exact).
    """
    if state["kind"] == "pickle":
        restored = _loads(state["bytes"])   # UnsafeSnapshot before the running env is closed
        env.close()
        return restored, None
    if state["kind"] != "stats":
        raise ValueError(f"restore_env_state: unknown snapshot kind {state['kind']!r}")
    obs_w, rew_w = find_wrapper(env, NormalizeObservation), find_wrapper(env, NormalizeReward)
    if state["obs_rms"] is not None and obs_w is not None:
        obs_w.obs_rms = copy.deepcopy(state["obs_rms"])
    if state["return_rms"] is not None and rew_w is not None:
        rew_w.return_rms = copy.deepcopy(state["return_rms"])
    obs, _ = env.reset(seed=seed)
    return env, obs
