id: sac-humanoid
description: 'SAC on Humanoid-v5 with the SAC paper''s settings: 2 x 256 ReLU actor
  and twin critics, batch 256, learning rate 3e-4, a 1M-transition replay buffer,
  tau 0.005, gamma 0.99, the entropy temperature learned towards -|A|, one gradient
  step per env step, 5000 random steps first. The hidden layers'' matmuls run in bfloat16
  (parameters, output layers and losses in float32).

  '
env:
  id: Humanoid-v5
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
  critic_lr: 0.0003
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
  total_steps: 1000000
  checkpoint_every: 20000
  log_every: 1000
  device: auto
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
