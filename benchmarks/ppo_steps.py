"""Benchmark: acbook PPO against Stable-Baselines3 PPO, the lecture's Humanoid design, same run.

specs/ppo-humanoid.yaml: Humanoid-v5, 8 sync envs x 2048 steps (16,384 transitions per update),
10 epochs of 32 minibatches of 512, clip 0.2, GAE (0.99, 0.95), lr 3e-4, separate 2 x 256 tanh
actor and critic, observation and reward normalization, value clipping 0.2. SB3 gets the same:
DummyVecEnv of 8 + VecNormalize, n_steps 2048, batch_size 512, n_epochs 10, clip_range_vf 0.2,
net_arch pi/vf [256, 256] tanh, orthogonal init, log-std init 0, device cpu.

Each library runs in a worker process of its own (neither shares the other's threads, allocator
or envs) and each round times one full update (collection + learning) of each, interleaved,
after a warm-up update each. The table reports the median over rounds of steps/s, the ratio
acbook / SB3, and ceilings measured in the same run: random actions through the 8 gymnasium envs
alone (what stepping costs), and that plus acbook's policy forward pass per step.

acbook runs the spec as written: EnvPool's threaded Humanoid-v5 (``env.backend``, extra
acbook[fast]) with ``env.threads`` C++ threads, and ``train.threads`` torch threads while it
learns (one while it collects). ``--backend``, ``--env-threads``, ``--learner-threads`` and
``--hidden-dtype`` (``algo.hidden_dtype`` of the learning phase) override those; with EnvPool the table adds rows for its envs alone. SB3 keeps its DummyVecEnv.

    .venv/bin/python benchmarks/ppo_steps.py [--rounds 3] [--backend gymnasium]
        [--env-threads 2] [--learner-threads 1] [--hidden-dtype bfloat16]

Needs stable-baselines3 (benchmarks/requirements.txt), not a dependency of acbook.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import platform
import statistics
import time

import numpy as np
import torch

from acbook.envs import make_vector_env
from acbook.experiments.spec import load_spec, resolve
from acbook.learners.ppo import PPO
from acbook.paths import specs_dir


def sb3_model(spec, seed):
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    a, net = spec.algo, spec.network
    env = VecNormalize(make_vec_env(spec.env.id, n_envs=spec.env.num_envs, seed=seed), gamma=a.gamma)
    return SB3PPO("MlpPolicy", env, learning_rate=a.lr, n_steps=a.rollout_steps, batch_size=a.minibatch_size,
                  n_epochs=a.epochs, gamma=a.gamma, gae_lambda=a.lam, clip_range=a.clip_eps,
                  clip_range_vf=a.vf_clip, ent_coef=a.ent_coef, vf_coef=a.vf_coef,
                  max_grad_norm=a.max_grad_norm, normalize_advantage=a.norm_adv, seed=seed, device="cpu",
                  verbose=0, policy_kwargs=dict(net_arch=dict(pi=list(net.hidden), vf=list(net.hidden)),
                                                activation_fn=torch.nn.Tanh, log_std_init=net.log_std_init,
                                                ortho_init=True))


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def with_backend(spec, backend: str, threads: int):
    """``spec`` with ``env.backend`` (and ``env.threads``) set."""
    env = spec.env.model_copy(update={"backend": backend, "threads": threads})
    return spec.model_copy(update={"env": env})


def with_threads(spec, threads: int):
    """``spec`` with ``train.threads`` (torch threads while learning; collection keeps one)."""
    return spec.model_copy(update={"train": spec.train.model_copy(update={"threads": threads})})


def ceiling(spec, seed, steps, policy=None) -> float:
    """steps/s of the 8 envs alone (random actions), or with ``policy``'s forward pass per step."""
    env = make_vector_env(spec.env, seed, gamma=spec.algo.gamma)
    obs, _ = env.reset(seed=seed)
    n = steps // env.num_envs

    def run():
        nonlocal obs
        for _ in range(n):
            if policy is None:
                a = env.action_space.sample()
            else:
                with torch.no_grad():
                    a = policy(torch.as_tensor(obs, dtype=torch.float32)).sample().numpy()
            obs, *_ = env.step(np.clip(a, -0.4, 0.4))
    rate = n * env.num_envs / timed(run)
    env.close()
    return rate


def _worker(conn, library: str, spec, seed: int, threads: int) -> None:
    """One library in its own process with ``threads`` torch threads: build it, then time one
    update per request."""
    torch.set_num_threads(threads)
    batch = spec.env.num_envs * spec.algo.rollout_steps
    if library == "acbook":
        model = PPO(spec, seed)
        step = model.update
    else:
        model = sb3_model(spec, seed)
        step = lambda: model.learn(batch, reset_num_timesteps=False)  # noqa: E731
    step()  # warm-up
    conn.send("ready")
    while conn.recv() == "update":
        torch.set_num_threads(threads)
        conn.send(timed(step))
    if library == "acbook":
        model.close()


class Library:
    """A library's PPO in a worker process of its own (neither sees the other's threads or memory)."""

    def __init__(self, library: str, spec, seed: int, threads: int):
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, library, spec, seed, threads), daemon=True)
        self.proc.start()
        assert self.conn.recv() == "ready"

    def update_seconds(self) -> float:
        self.conn.send("update")
        return self.conn.recv()

    def close(self) -> None:
        self.conn.send("stop")
        self.proc.join(timeout=60)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--threads", type=int, default=1, help="torch threads for SB3 and the ceilings")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--profile", default="full", help="spec profile (smoke: a quick check of the script)")
    p.add_argument("--backend", choices=["gymnasium", "envpool"], default=None,
                   help="env.backend for acbook's learner (default: the spec's; SB3 keeps gymnasium)")
    p.add_argument("--env-threads", type=int, default=None, help="EnvPool worker threads (default: env.threads)")
    p.add_argument("--learner-threads", type=int, default=None,
                   help="torch threads in acbook's learning phase (default: train.threads)")
    p.add_argument("--hidden-dtype", choices=["float32", "bfloat16"], default=None,
                   help="algo.hidden_dtype of acbook's learning phase (default: the spec's)")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    import gymnasium
    import stable_baselines3

    ours_spec = resolve(load_spec(specs_dir() / "ppo-humanoid.yaml"), args.profile)
    ours_spec = with_backend(ours_spec, args.backend or ours_spec.env.backend,
                             args.env_threads or ours_spec.env.threads)
    if args.hidden_dtype:
        ours_spec = ours_spec.model_copy(update={"algo": ours_spec.algo.model_copy(
            update={"hidden_dtype": args.hidden_dtype})})
    learner_threads = args.learner_threads or ours_spec.train.threads
    spec = with_backend(ours_spec, "gymnasium", 2)   # SB3's envs and the ceilings: gymnasium's
    batch = spec.env.num_envs * spec.algo.rollout_steps
    print(f"PPO throughput, {spec.env.id}: {spec.env.num_envs} envs x {spec.algo.rollout_steps} steps = "
          f"{batch} per update, {spec.algo.epochs} epochs x {batch // spec.algo.minibatch_size} minibatches "
          f"of {spec.algo.minibatch_size}; one update per library per round, {args.rounds} rounds, "
          f"each library in its own process")
    print(f"torch {torch.__version__}, stable-baselines3 {stable_baselines3.__version__}, gymnasium "
          f"{gymnasium.__version__}, python {platform.python_version()}, {platform.machine()}")
    backend = ours_spec.env.backend
    print(f"acbook: env.backend {backend}" + (f" ({ours_spec.env.threads} EnvPool threads)"
          if backend == "envpool" else "") + f", learning-phase torch threads {learner_threads} "
          f"(collection: 1), hidden layers {ours_spec.algo.hidden_dtype} while learning; SB3: DummyVecEnv, torch threads {args.threads}")
    # as the runner does: train.threads torch threads (acbook's collection drops to one by itself)
    ours = Library("acbook", with_threads(ours_spec, learner_threads), args.seed, learner_threads)
    theirs = Library("sb3", spec, args.seed, args.threads)
    rows = {"acbook PPO": [], "SB3 PPO": [], "envs alone (random actions)": [],
            "envs + acbook policy forward (collection only)": []}
    if backend == "envpool":
        rows["EnvPool envs alone (random actions)"] = []
        rows["EnvPool envs + acbook policy forward"] = []
    policy = PPO(with_backend(spec, "gymnasium", 2), args.seed).policy   # untrained, as it collects
    for _ in range(args.rounds):
        rows["acbook PPO"].append(batch / ours.update_seconds())
        rows["SB3 PPO"].append(batch / theirs.update_seconds())
        rows["envs alone (random actions)"].append(ceiling(spec, args.seed, batch // 4))
        rows["envs + acbook policy forward (collection only)"].append(ceiling(spec, args.seed, batch // 4, policy))
        if backend == "envpool":
            rows["EnvPool envs alone (random actions)"].append(ceiling(ours_spec, args.seed, batch // 4))
            rows["EnvPool envs + acbook policy forward"].append(ceiling(ours_spec, args.seed, batch // 4, policy))
    ours.close()
    theirs.close()
    med = {k: statistics.median(v) for k, v in rows.items()}
    for k, v in rows.items():
        print(f"{k:48s} {med[k]:8.0f} steps/s   ({', '.join(f'{x:.0f}' for x in v)})")
    print(f"ratio acbook / SB3: {med['acbook PPO'] / med['SB3 PPO']:.2f}")
    print(f"seconds per update: acbook {batch / med['acbook PPO']:.2f}, SB3 {batch / med['SB3 PPO']:.2f}")


if __name__ == "__main__":
    main()
