id: sac-pendulum
description: 'Chapter 10''s SAC runs on Pendulum-v1, small networks and a small buffer
  so that a run takes a minute on one core: the twin-critic measurement (baseline:
  min of two critics; single_critic: the first critic alone in the target and the
  actor''s loss; both probe their critics against Monte Carlo returns every 500 steps,
  probes.csv) and the temperature experiment (baseline: alpha learned towards -|A|;
  two fixed values, which need no probes). One update is one env step and one gradient
  step, logged on every update, so the chapter can follow alpha and the batch entropy
  step by step.

  '
env:
  id: Pendulum-v1
  num_envs: 1
  vectorization: sync
  normalize_obs: false
  normalize_reward: false
  clip_obs: null
  clip_reward: null
  max_episode_steps: null
  backend: gymnasium
  threads: 2
algo:
  name: sac
  gamma: 0.99
  tau: 0.005
  batch_size: 128
  buffer_size: 10000
  learning_starts: 400
  actor_lr: 0.001
  critic_lr: 0.001
  alpha: auto
  target_entropy: null
  utd: 1.0
  twin: true
  hidden_dtype: float32
  probe_every: 500
network:
  hidden:
  - 64
  - 64
  activation: relu
  shared: false
  init: orthogonal
  log_std_init: 0.0
train:
  total_steps: 6000
  checkpoint_every: 1000
  log_every: 1
  device: cpu
  threads: 1
  warm_start: null
eval:
  every_steps: 2000
  episodes: 5
  deterministic: true
seeds:
- 0
- 1
- 2
