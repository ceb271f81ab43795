"""A trained policy as a file of its own: the actor and its observation statistics. See chapter 11.

``policy.pt`` holds only tensors, numbers and strings, so it loads with
``torch.load(weights_only=True)``: no learner, no replay buffer, no unpickled code. The runner
writes it into a seed's folder when the seed finishes (learners that have ``policy_state()``);
:func:`load` gives a :class:`Policy` that acts, and :func:`walk` evaluates it on the env it was
trained on, measuring what "stays up" means: return, episode length, distance along x and mean
forward velocity.
"""

from __future__ import annotations

import os
import statistics
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from acbook import envs as _envs

__all__ = ["Policy", "Walk", "clipped_share", "from_checkpoint", "load", "policy_state", "save", "walk", "FILE"]

FILE = "policy.pt"
FORMAT = 1


@dataclass
class Policy:
    """π(a|s) rebuilt from a policy file; ``act`` takes normalized observations, as the actor did."""

    actor: torch.nn.Module
    kind: str              # "actor_critic_net" (A2C, PPO) or "squashed_gaussian" (SAC)
    env: dict[str, Any]    # the spec's env section the policy was trained on
    obs_rms: dict[str, torch.Tensor] | None   # mean, var, count of the observation normalizer

    @torch.no_grad()
    def distribution(self, obs: torch.Tensor):
        return self.actor.dist(obs) if self.kind == "actor_critic_net" else self.actor(obs)

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = True, generator: torch.Generator | None = None) -> np.ndarray:
        """Actions for a batch of (already normalized) observations: the deterministic action, or a sample."""
        d = self.distribution(torch.as_tensor(obs, dtype=torch.float32))
        return (d.deterministic() if deterministic else d.sample(generator)).numpy()

    def make_env(self, num_envs: int = 1, **make_kwargs) -> gym.vector.VectorEnv:
        """gymnasium's env of the training spec (EnvPool runs too), normalized with the frozen statistics."""
        spec = SimpleNamespace(**{**self.env, "backend": "gymnasium", "vectorization": "sync"})
        env = _envs.make_vector_env(spec, 0, num_envs=num_envs, normalize_reward=False, make_kwargs=make_kwargs or None)
        norm = _envs.find_wrapper(env, gym.wrappers.vector.NormalizeObservation)
        if (norm is None) != (self.obs_rms is None):
            raise ValueError("policy file: its observation statistics and its env's normalize_obs disagree")
        if norm is not None:
            norm.obs_rms.mean = self.obs_rms["mean"].double().numpy().copy()
            norm.obs_rms.var = self.obs_rms["var"].double().numpy().copy()
            norm.obs_rms.count = float(self.obs_rms["count"])
            norm.update_running_mean = False
        return env


def policy_state(actor: torch.nn.Module, network) -> dict:
    """What a policy file needs of a learner's actor (``network``: the spec's network section):
    an :class:`acbook.nets.ActorCriticNet`'s actor parameters, or a SAC actor's state."""
    from acbook.nets import ActorCriticNet, SquashedGaussianActor

    if isinstance(actor, ActorCriticNet):
        params = {k: v.detach().cpu().clone() for k, v in actor.actor_parameters().items()}
        return {"kind": "actor_critic_net", "params": params,
                "network": {"hidden": list(network.hidden), "activation": network.activation,
                            "shared": bool(network.shared)}}
    if isinstance(actor, SquashedGaussianActor):
        return {"kind": "squashed_gaussian", "params": {k: v.detach().cpu().clone() for k, v in actor.state_dict().items()},
                "network": {"hidden": list(network.hidden), "activation": network.activation,
                            "hidden_dtype": str(actor.hidden_dtype).removeprefix("torch.")}}   # as it acted in training
    raise TypeError(f"policy_state: no policy file for a {type(actor).__name__}")


def save(path: str | Path, learner) -> None:
    """Write ``learner``'s policy (its ``policy_state()``, the env section, the normalizer) to ``path``."""
    norm = _envs.find_wrapper(learner.loop.env, gym.wrappers.vector.NormalizeObservation)
    state = learner.policy_state()
    env = learner.env_config.model_dump()
    obs_rms = None if norm is None else _rms(norm.obs_rms)
    action = _action(learner.loop.env.single_action_space)
    obs_dim = int(np.prod(learner.loop.env.single_observation_space.shape))
    blob = {"format": FORMAT, "kind": state["kind"], "network": state["network"], "params": state["params"],
            "obs_dim": obs_dim, "action": action, "env": env, "obs_rms": obs_rms}
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(blob, tmp)
    os.replace(tmp, path)   # a reader sees the old file or the new one, never half of one


def _rms(rms) -> dict:
    """A running mean/variance (gymnasium's RunningMeanStd) as a policy file stores it."""
    return {"mean": torch.as_tensor(rms.mean), "var": torch.as_tensor(rms.var), "count": float(rms.count)}


def _action(space) -> dict:
    """An action space as a policy file stores it: ``n`` of a discrete one, the box's bounds."""
    return ({"n": int(space.n)} if isinstance(space, gym.spaces.Discrete) else
            {"low": torch.as_tensor(space.low), "high": torch.as_tensor(space.high)})


def load(path: str | Path) -> Policy:
    """The :class:`Policy` in a policy file (``weights_only``: nothing but tensors and plain values)."""
    path = Path(path)
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no policy file (a seed writes one when it finishes)") from None
    except Exception as e:   # UnpicklingError on anything but tensors and plain values
        raise ValueError(f"{path} is not a policy file ({type(e).__name__}: {str(e).splitlines()[0][:200]})") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"{path} is not an acbook policy file of format {FORMAT}")
    return _from_blob(blob, str(path))


def from_checkpoint(state: dict, spec) -> Policy:
    """The policy inside a run's checkpoint ``state`` (as ``acbook.experiments.run.checkpoint.load``
    returns it; ``spec``: the run's resolved spec), for a seed that has not finished yet: the
    :class:`Policy` its policy file would hold at that update. See chapter 11."""
    learner = state["learner"]
    probe = gym.make(spec.env.id)   # the spaces only
    obs_dim, space = int(np.prod(probe.observation_space.shape)), probe.action_space
    probe.close()
    net = spec.network
    if "net" in learner:       # A2C, PPO: an ActorCriticNet (its critic is not needed to act)
        kind, params = "actor_critic_net", learner["net"]
        network = {"hidden": list(net.hidden), "activation": net.activation, "shared": bool(net.shared)}
    elif "actor" in learner:   # SAC
        kind, params = "squashed_gaussian", learner["actor"]
        network = {"hidden": list(net.hidden), "activation": net.activation,
                   "hidden_dtype": getattr(spec.algo, "hidden_dtype", "float32")}
    else:
        raise ValueError(f"checkpoint: no actor in its learner state (keys {sorted(learner)})")
    rms = ((learner.get("loop") or {}).get("env") or {}).get("obs_rms")
    if rms is None and spec.env.normalize_obs:
        raise ValueError(f"checkpoint of {spec.env.id}: its observation statistics are inside a pickled env "
                         "snapshot, which is not read here; the seed's policy file has them")
    blob = {"kind": kind, "network": network, "params": params, "obs_dim": obs_dim, "action": _action(space),
            "env": spec.env.model_dump(), "obs_rms": None if rms is None else _rms(rms)}
    return _from_blob(blob, f"checkpoint of {spec.env.id}")


def _from_blob(blob: dict, where: str) -> Policy:
    """The :class:`Policy` a policy file's dict describes (``where`` names it in errors)."""
    from acbook.nets import ActorCriticNet, SquashedGaussianActor

    obs_space = gym.spaces.Box(-np.inf, np.inf, (blob["obs_dim"],), np.float32)
    act = blob["action"]
    space = (gym.spaces.Discrete(act["n"]) if "n" in act else
             gym.spaces.Box(act["low"].numpy(), act["high"].numpy(), dtype=np.float32))
    net = blob["network"]
    if blob["kind"] == "actor_critic_net":
        actor = ActorCriticNet(obs_space, space, hidden=net["hidden"], activation=net["activation"],
                               shared=net["shared"])
        missing, unexpected = actor.load_state_dict(blob["params"], strict=False)
        if unexpected or any(not k.startswith(("critic.", "value_head.")) for k in missing):
            raise ValueError(f"{where}: its parameters do not fit the network it describes "
                             f"(missing {missing}, unexpected {unexpected})")
    elif blob["kind"] == "squashed_gaussian":
        actor = SquashedGaussianActor(blob["obs_dim"], space, net["hidden"], activation=net["activation"],
                                      hidden_dtype={"float32": torch.float32, "bfloat16": torch.bfloat16}[net.get("hidden_dtype", "float32")])
        actor.load_state_dict(blob["params"])
    else:
        raise ValueError(f"{where}: unknown policy kind {blob['kind']!r}")
    return Policy(actor.eval(), blob["kind"], blob["env"], blob["obs_rms"])


@dataclass
class Walk:
    """Deterministic episodes of a policy: per-episode returns, lengths, x distance and velocity."""

    returns: list[float]
    lengths: list[int]
    distance: list[float]   # x at the end minus x at the start (m)
    velocity: list[float]   # mean forward velocity, distance / (length * dt) (m/s)
    terms: list[dict[str, float]]   # each episode's sum of every ``reward_*`` term the env reports
    clipped: list[float]    # per episode: the share of a sampled action's components outside the box

    def summary(self) -> dict[str, float]:
        return {"return": statistics.fmean(self.returns), "length": statistics.fmean(self.lengths),
                "distance": statistics.fmean(self.distance), "velocity": statistics.fmean(self.velocity)}


@torch.no_grad()
def clipped_share(policy: Policy, obs: np.ndarray, low: np.ndarray, high: np.ndarray) -> float:
    """The expected share of the components of an action *sampled* from π(·|s) that lie outside the
    box [low, high], averaged over the states ``obs``: what an env that clips its actions moves onto
    a bound. A Gaussian policy (PPO) is scored in closed form per state; a tanh-squashed one (SAC)
    stays inside its box, 0. See chapters 10 and 11."""
    if policy.kind != "actor_critic_net":
        return 0.0
    from acbook.soft import gaussian_clip_share

    d = policy.distribution(torch.as_tensor(obs, dtype=torch.float32))
    return float(gaussian_clip_share(d.mean, d.log_std.exp(), torch.as_tensor(low), torch.as_tensor(high)).mean())


def walk(policy: Policy, episodes: int = 5, seed: int = 0) -> Walk:
    """``episodes`` deterministic episodes, episode i reset with seed ``seed + i``; x is the
    MuJoCo root's ``qpos[0]`` (read after each step: the vector env resets only on the step after
    the last). Along the way, :func:`clipped_share` of the states visited. See chapter 11."""
    env = policy.make_env(1)
    sim = env.unwrapped.envs[0].unwrapped   # the MuJoCo env under the wrappers
    space = env.single_action_space
    clip = (lambda a: np.clip(a, space.low, space.high)) if hasattr(space, "low") else (lambda a: a)
    out = Walk([], [], [], [], [], [])
    try:
        for i in range(int(episodes)):
            o, _ = env.reset(seed=seed + i)
            x0 = x = float(sim.data.qpos[0])
            total, n, done, terms, seen = 0.0, 0, False, {}, []
            while not done:
                seen.append(o[0])
                o, r, te, tr, info = env.step(clip(policy.act(o)))
                x = float(sim.data.qpos[0])
                total, n, done = total + float(r[0]), n + 1, bool(te[0] or tr[0])
                for k in (k for k in info if k.startswith("reward_")):
                    terms[k] = terms.get(k, 0.0) + float(info[k][0])
            out.returns.append(total)
            out.lengths.append(n)
            out.distance.append(x - x0)
            out.velocity.append((x - x0) / (n * float(sim.dt)))
            out.terms.append(terms)
            out.clipped.append(clipped_share(policy, np.stack(seen), space.low, space.high)
                               if hasattr(space, "low") else 0.0)
    finally:
        env.close()
    return out
