"""The algorithm registry: each `algo.name` with its spec section and its learner class.

This is the one list of algorithms: the spec's `algo` union and the runner's learner lookup both
come from ``ALGORITHMS``. A new algorithm adds its section here and one entry to the registry.
"""

from __future__ import annotations

import functools
import importlib
import inspect
from dataclasses import dataclass
from typing import Annotated, Any, Callable, Literal, Union

from pydantic import Field

from acbook.experiments.fields import Bool, Float, NonNegFloat, NonNegInt, PosFloat, PosInt, UnitFloat, _Section


class ActorCriticAlgo(_Section):
    """One-step / n-step actor-critic with optional GAE. See chapters 5 to 8."""

    name: Literal["actor_critic"]
    gamma: UnitFloat = 0.99                  # γ, discount factor
    rollout_steps: PosInt = 5                # steps per env per update
    nstep: PosInt = 5                        # n of the critic's n-step targets
    advantage: Literal["td", "gae"] = "td"   # one-step TD error or GAE(λ)
    lam: UnitFloat = 0.95                    # λ of GAE (used when advantage = gae)
    actor_lr: PosFloat = 1e-3
    critic_lr: PosFloat = 3e-3
    critic_updates: PosInt = 1               # critic gradient steps per update
    use_baseline: Bool = True                # False: advantages are n-step returns (REINFORCE-style)
    entropy_coef: NonNegFloat = 0.0
    max_grad_norm: PosFloat | None = 0.5     # None: no clipping
    diagnostics_every: PosInt = 10           # updates between per-env gradient statistics (actor_grad_var/snr)


class PPOAlgo(_Section):
    """PPO with the clipped surrogate. See chapter 9. Defaults: CleanRL's continuous-action PPO."""

    name: Literal["ppo"]
    gamma: UnitFloat = 0.99                  # γ, discount factor
    lam: UnitFloat = 0.95                    # λ of GAE
    rollout_steps: PosInt = 2048             # steps per env per update
    epochs: PosInt = 10                      # passes over each batch
    minibatch_size: PosInt = 64              # must divide env.num_envs × rollout_steps
    clip_eps: PosFloat = 0.2                 # ε: the ratio is clipped to [1 − ε, 1 + ε]
    lr: PosFloat = 3e-4
    lr_schedule: Literal["constant", "linear"] = "linear"  # linear: decays to 0 over the run
    ent_coef: NonNegFloat = 0.0              # entropy bonus
    vf_coef: NonNegFloat = 0.5               # weight of the value loss
    vf_clip: PosFloat | None = None          # clip V around its collecting value (None: off)
    max_grad_norm: PosFloat | None = 0.5     # global gradient-norm clip (None: off)
    target_kl: PosFloat | None = None        # stop the epochs once approx KL exceeds it (None: off)
    norm_adv: Bool = True                    # normalize advantages per minibatch
    log_advantages: Bool = False             # also log the raw advantages' mean and sign, V and its targets
    hidden_dtype: Literal["float32", "bfloat16"] = "float32"  # the hidden layers' matmuls (bfloat16: AMX)


def _ppo_checks(spec) -> list[tuple[str, str]]:
    batch = spec.env.num_envs * spec.algo.rollout_steps
    if batch % spec.algo.minibatch_size:
        return [("algo.minibatch_size", f"{spec.algo.minibatch_size} does not divide the batch "
                 f"env.num_envs × algo.rollout_steps = {spec.env.num_envs} × {spec.algo.rollout_steps} = {batch}")]
    return []


class SACAlgo(_Section):
    """Soft actor-critic with twin Q critics and a replay buffer. See chapter 10.
    Defaults: the SAC paper's (and CleanRL's sac_continuous_action)."""

    name: Literal["sac"]
    gamma: UnitFloat = 0.99                  # γ, discount factor
    tau: PosFloat = 0.005                    # Polyak step of the target critics, in (0, 1]
    batch_size: PosInt = 256
    buffer_size: PosInt = 1_000_000          # transitions kept (all envs together)
    learning_starts: NonNegInt = 5000        # env steps of uniformly random actions first
    actor_lr: PosFloat = 3e-4
    critic_lr: PosFloat = 3e-4               # also the temperature's, with alpha: auto
    alpha: Union[PosFloat, Literal["auto"]] = "auto"  # entropy temperature α, or learned
    target_entropy: Float | None = None      # with alpha: auto; None: −|A|
    utd: PosFloat = 1.0                      # gradient steps per env step
    twin: Bool = True                        # target and actor use min(Q1, Q2); False: Q1 alone
    hidden_dtype: Literal["float32", "bfloat16"] = "float32"  # the hidden layers' matmuls (bfloat16: AMX)


@functools.lru_cache(maxsize=None)
def _action_space(env_id: str):
    import gymnasium

    env = gymnasium.make(env_id)
    try:
        return env.action_space
    finally:
        env.close()


def _sac_checks(spec) -> list[tuple[str, str]]:
    a, errors = spec.algo, []
    if a.batch_size > a.buffer_size:
        errors.append(("algo.batch_size", f"{a.batch_size} is larger than algo.buffer_size = {a.buffer_size}"))
    if a.learning_starts > spec.train.total_steps:
        errors.append(("algo.learning_starts", f"{a.learning_starts} is more than train.total_steps = "
                       f"{spec.train.total_steps}: the run would never learn"))
    if a.tau > 1:
        errors.append(("algo.tau", f"must be in (0, 1], got {a.tau}"))
    if a.buffer_size < 2 * spec.env.num_envs:
        errors.append(("algo.buffer_size", f"{a.buffer_size} holds fewer than 2 steps of env.num_envs = "
                       f"{spec.env.num_envs} envs"))
    space = _action_space(spec.env.id)
    if not (hasattr(space, "low") and len(space.shape) == 1):
        errors.append(("env.id", f"{spec.env.id} has {type(space).__name__} actions; SAC here is for "
                       "continuous (1-D Box) actions: use ppo or actor_critic for discrete ones"))
    return errors


@dataclass(frozen=True)
class Algorithm:
    section: type[_Section]  # the pydantic model of the spec's `algo` section
    learner: str             # "module:Class", imported only when a run starts
    checks: Callable[[Any], list[tuple[str, str]]] | None = None  # cross-section checks of a Spec


ALGORITHMS: dict[str, Algorithm] = {
    "actor_critic": Algorithm(ActorCriticAlgo, "acbook.learners.a2c:ActorCritic"),
    "ppo": Algorithm(PPOAlgo, "acbook.learners.ppo:PPO", _ppo_checks),
    "sac": Algorithm(SACAlgo, "acbook.learners.sac:SAC", _sac_checks),
}
ALGOS: dict[str, type[_Section]] = {name: a.section for name, a in ALGORITHMS.items()}
AlgoSpec = Annotated[Union[tuple(ALGOS.values())], Field(discriminator="name")]


class LearnerError(KeyError):
    """A learner that cannot run: not registered, not importable, not a class, or not a learner."""

    def __str__(self) -> str:   # KeyError would quote the message
        return str(self.args[0])


def learner_class(name: str) -> type:
    """The learner class registered for `algo.name`, or a "module:Class" path (tests, experiments).

    LearnerError (one line) unless the path imports to a class that has the methods of the
    learner contract (`acbook.learners.base.Learner`) and is built as ``Learner(spec, seed)``."""
    target = ALGORITHMS[name].learner if name in ALGORITHMS else name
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
