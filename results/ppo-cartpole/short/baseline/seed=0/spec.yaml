id: ppo-cartpole
description: 'Chapter 9''s PPO against A2C on CartPole-v1 at equal environment steps:
  CleanRL''s ppo.py settings for CartPole as the baseline (4 envs x 128 steps, 4 epochs
  of 4 minibatches of 128, clip 0.2, lr 2.5e-4 linear to 0, entropy 0.01, value loss
  0.5 x 1/2 (vf_coef 0.25 here: acbook''s value loss has no 1/2) with clipping 0.2,
  gradient clip 0.5, GAE (0.99, 0.95), 2 x 64 tanh), and the same with one epoch,
  so that every transition is used once. The A2C side is specs/breakit-cartpole.yaml''s
  baseline at its short profile (100k steps).

  '
env:
  id: CartPole-v1
  num_envs: 4
  vectorization: sync
  normalize_obs: false
  normalize_reward: false
  clip_obs: null
  clip_reward: null
  max_episode_steps: null
  backend: gymnasium
  threads: 2
algo:
  name: ppo
  gamma: 0.99
  lam: 0.95
  rollout_steps: 128
  epochs: 4
  minibatch_size: 128
  clip_eps: 0.2
  lr: 0.00025
  lr_schedule: linear
  ent_coef: 0.01
  vf_coef: 0.25
  vf_clip: 0.2
  max_grad_norm: 0.5
  target_kl: null
  norm_adv: true
  log_advantages: false
  hidden_dtype: float32
network:
  hidden:
  - 64
  - 64
  activation: tanh
  shared: false
  init: orthogonal
  log_std_init: 0.0
train:
  total_steps: 100000
  checkpoint_every: 50
  log_every: 1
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
- 3
- 4
