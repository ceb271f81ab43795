"""The algorithm registry: each `algo.name` with its config (the spec's `algo` section) and its
learner class.

This is the one list of algorithms: the spec's `algo` union and the runner's learner lookup both
come from ``ALGORITHMS``. A new algorithm writes its config beside its learner
(:mod:`acbook.learners.configs`) and adds one entry here.
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from typing import Annotated, Union

from pydantic import Field

from acbook.configs import Config
from acbook.learners.a2c import ActorCritic
from acbook.learners.configs import A2CConfig, PPOConfig, SACConfig
from acbook.learners.ppo import PPO
from acbook.learners.sac import SAC


@dataclass(frozen=True)
class Algorithm:
    section: type[Config]   # the spec's `algo` section: the learner's config
    learner: type           # the learner class, built as learner(spec, seed)


ALGORITHMS: dict[str, Algorithm] = {
    "actor_critic": Algorithm(A2CConfig, ActorCritic),
    "ppo": Algorithm(PPOConfig, PPO),
    "sac": Algorithm(SACConfig, SAC),
}
ALGOS: dict[str, type[Config]] = {name: a.section for name, a in ALGORITHMS.items()}
AlgoSpec = Annotated[Union[tuple(ALGOS.values())], Field(discriminator="name")]


class LearnerError(KeyError):
    """A learner that cannot run: not registered, not importable, not a class, or not a learner."""

    def __str__(self) -> str:   # KeyError would quote the message
        return str(self.args[0])


def class_path(cls: type | str) -> str:
    """"module:Class" of a learner class (a path given as a string is returned as it is)."""
    return cls if isinstance(cls, str) else f"{cls.__module__}:{cls.__qualname__}"


def learner_class(name: str) -> type:
    """The learner class registered for `algo.name`, or a "module:Class" path (tests, experiments).

    LearnerError (one line) unless the path imports to a class that has the methods of the
    learner contract (`acbook.learners.base.Learner`) and is built as ``Learner(spec, seed)``."""
    target = ALGORITHMS[name].learner if name in ALGORITHMS else name
    if inspect.isclass(target):
        return target
    module, _, attr = target.partition(":")
    if not module or not attr:
        raise LearnerError(f"no learner registered for algo {name!r}; known: {', '.join(ALGORITHMS)}, "
                           "or a class as MODULE:CLASS")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except ImportError as e:
        raise LearnerError(f"{target}: cannot import module {module!r} ({type(e).__name__}: {e})") from None
    except AttributeError:
        raise LearnerError(f"{target}: module {module!r} has no {attr!r}") from None
    except Exception as e:   # the module's own code failed (SyntaxError, ...)
        raise LearnerError(f"{target}: importing module {module!r} failed ({type(e).__name__}: {e})") from None
    if not inspect.isclass(cls):
        raise LearnerError(f"{target}: is a {type(cls).__name__}, not a learner class")
    missing = [m for m in _CONTRACT if not callable(getattr(cls, m, None))]
    if missing:
        raise LearnerError(f"{target}: is not a learner: it has no {', '.join(missing)} "
                           "(the contract of acbook.learners.base.Learner)")
    try:
        inspect.signature(cls).bind(None, 0)
    except TypeError:
        raise LearnerError(f"{target}: is not a learner: it is not built as {attr}(spec, seed)") from None
    except ValueError:   # no signature to inspect (a builtin type): nothing more to check
        pass
    return cls


# The methods of the learner contract (its Protocol's, __init__ aside).
_CONTRACT = ("update", "pop_episodes", "evaluate", "state_dict", "load_state_dict", "close")
