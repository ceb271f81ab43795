id: sac-hopper
description: 'Chapter 10''s SAC runs on Hopper-v5, the SAC paper''s settings as in
  sac-humanoid (CleanRL''s sac_continuous_action defaults, except that the actor and
  the temperature update on every step here), for the peer comparison at 300k steps
  and the temperature experiment: alpha learned (auto) against two fixed values.

  '
env:
  id: Hopper-v5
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
  batch_size: 256
  buffer_size: 1000000
  learning_starts: 5000
  actor_lr: 0.0003
  critic_lr: 0.001
  alpha: auto
  target_entropy: null
  utd: 1.0
  twin: true
  hidden_dtype: float32
network:
  hidden:
  - 256
  - 256
  activation: relu
  shared: false
  init: orthogonal
  log_std_init: 0.0
train:
  total_steps: 300000
  checkpoint_every: 20000
  log_every: 1000
  device: cpu
  threads: 1
  warm_start: null
eval:
  every_steps: 10000
  episodes: 5
  deterministic: true
seeds:
- 0
- 1
- 2
