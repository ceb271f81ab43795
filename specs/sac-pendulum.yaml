id: sac-pendulum
description: >
  Chapter 10's SAC runs on Pendulum-v1, small networks and a small buffer so that a run takes a
  minute on one core: the twin-critic measurement (baseline: min of two critics; single_critic:
  the first critic alone in the target and the actor's loss; both probe their critics against
  Monte Carlo returns every 500 steps, probes.csv) and the temperature experiment (baseline:
  alpha learned towards -|A|; two fixed values, which need no probes). One update is one env step and one
  gradient step, logged on every update, so the chapter can follow alpha and the batch entropy
  step by step.
env:
  id: Pendulum-v1
  num_envs: 1
  vectorization: sync
algo:
  name: sac
  batch_size: 128
  buffer_size: 10000
  learning_starts: 400
  actor_lr: 0.001
  critic_lr: 0.001
  alpha: auto
  probe_every: 500        # the critics against Monte Carlo returns (probes.csv): the twin-critic measurement
network:
  hidden: [64, 64]
  activation: relu
train:
  total_steps: 6000
  checkpoint_every: 1000
  log_every: 1
eval:
  every_steps: 2000
  episodes: 5
  deterministic: true
seeds: [0, 1, 2]
profiles:
  smoke: {train.total_steps: 500, algo.learning_starts: 300, algo.batch_size: 64, algo.probe_every: 100,
          eval.episodes: 1, seeds: [0]}
  short: {train.total_steps: 6000}
  full: {train.total_steps: 20000, seeds: [0, 1, 2, 3, 4]}
variants:
  single_critic: {algo.twin: false}
  fixed_alpha_small: {algo.alpha: 0.05, algo.probe_every: 0}
  fixed_alpha: {algo.alpha: 0.2, algo.probe_every: 0}
