id: ppo-humanoid
description: 'The lecture''s design answer for a simulated humanoid (chapter 11),
  exactly: PPO on Humanoid-v5 with separate actor and critic (2 x 256 tanh, orthogonal
  init, state-independent log-std starting at 0), GAE (gamma 0.99, lambda 0.95), 8
  envs x 2048 steps = 16,384 transitions per batch, 10 epochs of 32 minibatches of
  512, clip 0.2, lr 3e-4 decaying linearly to 0, no entropy bonus, observation normalization,
  reward scaling, per-minibatch advantage normalization and value clipping. The full
  profile is the lecture''s 50M steps. For speed only: EnvPool''s threaded Humanoid-v5
  (env.backend, acbook[fast]; chapter 9 compares it with gymnasium''s) and two torch
  threads in the learning phase, so that both cores work in both phases.

  '
env:
  id: Humanoid-v5
  num_envs: 8
  vectorization: sync
  normalize_obs: true
  normalize_reward: true
  clip_obs: 10.0
  clip_reward: 10.0
  max_episode_steps: null
  backend: envpool
  threads: 2
algo:
  name: ppo
  gamma: 0.99
  lam: 0.95
  rollout_steps: 2048
  epochs: 10
  minibatch_size: 512
  clip_eps: 0.2
  lr: 0.0003
  lr_schedule: linear
  ent_coef: 0.0
  vf_coef: 0.5
  vf_clip: 0.2
  max_grad_norm: 0.5
  target_kl: null
  norm_adv: true
  log_advantages: false
  hidden_dtype: float32
network:
  hidden:
  - 256
  - 256
  activation: tanh
  shared: false
  init: orthogonal
  log_std_init: 0.0
train:
  total_steps: 50000000
  checkpoint_every: 10
  log_every: 1
  device: auto
  threads: 2
  warm_start: null
eval:
  every_steps: 163840
  episodes: 5
  deterministic: true
seeds:
- 0
- 1
- 2
