"""Typed settings, checked once when they are built: the field types every config uses, and the
configs of the environment and of the networks. Torch-free. See specs/README.md.

Each learner's own settings sit beside it (:mod:`acbook.learners.configs`); an experiment spec
(:mod:`acbook.experiments.spec`) composes these configs with its budget, evaluation and seeds.

Numbers are strict (no bools, no "abc"), but numeric strings convert: YAML 1.1 (PyYAML) reads
``1e5`` and ``3e-4`` as strings, so ``total_steps: 1e5`` means 100000.
"""

from __future__ import annotations

import difflib
import math
import re
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, Strict, field_validator
from pydantic_core import PydanticCustomError

__all__ = ["Config", "EnvConfig", "NetworkConfig", "Int", "Float", "Bool", "PosInt", "NonNegInt", "PosFloat",
           "NonNegFloat", "UnitFloat", "Seed", "SEED_MAX", "NAME_MAX", "RESERVED_NAMES"]

# ----------------------------------------------------------------------------------------
# Numeric fields: strict (no bools, no "abc"), but numeric strings such as "1e5" convert.

_NUMERIC_STR = re.compile(r"^[-+]?(\d[\d_]*(\.\d*)?|\.\d+)([eE][-+]?\d+)?$")


def _number_from_str(v: Any) -> Any:
    if isinstance(v, str) and _NUMERIC_STR.match(v.strip()):
        return float(v.strip().replace("_", ""))
    return v


def _to_int(v: Any) -> Any:
    v = _number_from_str(v)
    if isinstance(v, float) and math.isfinite(v) and v.is_integer():
        return int(v)
    return v


def _to_float(v: Any) -> Any:
    v = _number_from_str(v)
    if isinstance(v, int) and not isinstance(v, bool):
        return float(v)
    return v


Int = Annotated[int, Strict(), BeforeValidator(_to_int)]
Float = Annotated[float, Strict(), BeforeValidator(_to_float), Field(allow_inf_nan=False)]
Bool = Annotated[bool, Strict()]
PosInt = Annotated[Int, Field(gt=0)]
NonNegInt = Annotated[Int, Field(ge=0)]
PosFloat = Annotated[Float, Field(gt=0)]
NonNegFloat = Annotated[Float, Field(ge=0)]
UnitFloat = Annotated[Float, Field(ge=0, le=1)]
SEED_MAX = 2**32 - 1                 # numpy and torch seeds are unsigned 32-bit
Seed = Annotated[Int, Field(ge=0, le=SEED_MAX)]
NAME_MAX = 255                       # bytes in one file name (ext4, xfs, btrfs, tmpfs, APFS)
RESERVED_NAMES = ("report", "ckpt")  # folders the results tree itself uses


class Config(BaseModel):
    """A block of settings: unknown keys are refused, values are checked when it is built and it
    cannot change afterwards (``model_copy(update=...)`` makes a changed copy, unchecked)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class EnvConfig(Config):
    """The training environments: which gymnasium env, how many side by side, and their wrappers."""

    id: str                                  # a gymnasium id, e.g. CartPole-v1
    num_envs: PosInt = 8                     # parallel environments
    vectorization: Literal["sync"] = "sync"  # gymnasium SyncVectorEnv: the envs step in turn, in this process
    normalize_obs: Bool = False              # gymnasium NormalizeObservation
    normalize_reward: Bool = False           # gymnasium NormalizeReward
    clip_obs: PosFloat | None = None         # normalized observations clipped to ±clip_obs
    clip_reward: PosFloat | None = None      # normalized rewards clipped to ±clip_reward
    max_episode_steps: PosInt | None = None  # TimeLimit override (None keeps the env's own)
    backend: Literal["gymnasium", "envpool"] = "gymnasium"  # envpool: C++ threads (acbook[fast])
    threads: PosInt = 2                      # EnvPool worker threads (backend envpool only)

    @field_validator("id")
    @classmethod
    def _known_env(cls, v: str) -> str:
        import gymnasium

        if v not in gymnasium.registry:
            close = difflib.get_close_matches(v, list(gymnasium.registry), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise PydanticCustomError("acbook", "unknown environment id {v}{hint}",
                                      {"v": repr(v), "hint": hint})
        return v

    @field_validator("backend")
    @classmethod
    def _envpool_knows_id(cls, v: str, info) -> str:
        from acbook.envs import envpool_ids

        env_id = info.data.get("id")
        ids = envpool_ids() if v == "envpool" else []
        if v == "envpool" and env_id is not None and env_id not in ids:
            why = ("envpool is not installed (pip install 'acbook[fast]')" if not ids
                   else f"EnvPool has no env {env_id!r}")
            raise PydanticCustomError("acbook", "backend 'envpool': {why}", {"why": why})
        return v


class NetworkConfig(Config):
    """The networks' shape (:class:`acbook.nets.ActorCriticNet`; SAC's actor and twin critics
    take ``hidden`` and ``activation``). See chapter 8, "Shared vs. Separate Networks"."""

    hidden: Annotated[list[PosInt], Field(min_length=1)] = [64, 64]
    activation: Literal["tanh", "relu"] = "tanh"
    shared: Bool = False                     # one backbone, two heads
    init: Literal["orthogonal", "default"] = "orthogonal"
    log_std_init: Float = 0.0                # continuous actions only
