id: ppo-cartpole
description: >
  Chapter 9's PPO against A2C on CartPole-v1 at equal environment steps: CleanRL's ppo.py settings
  for CartPole as the baseline (4 envs x 128 steps, 4 epochs of 4 minibatches of 128, clip 0.2,
  lr 2.5e-4 linear to 0, entropy 0.01, value loss 0.5 x 1/2 (vf_coef 0.25 here: acbook's value
  loss has no 1/2) with clipping 0.2, gradient clip 0.5, GAE (0.99, 0.95), 2 x 64 tanh), and the
  same with one epoch, so that every transition is used once. The A2C side is
  specs/breakit-cartpole.yaml's baseline at its short profile (100k steps).
env:
  id: CartPole-v1
  num_envs: 4
  vectorization: sync
  normalize_obs: false
  normalize_reward: false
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
  vf_coef: 0.25          # CleanRL's vf_coef 0.5 times the 1/2 in its value loss
  vf_clip: 0.2
  max_grad_norm: 0.5
  norm_adv: true
network:
  hidden: [64, 64]
  activation: tanh
  shared: false
  init: orthogonal
train:
  total_steps: 100000
  checkpoint_every: 50
  log_every: 1
eval:
  every_steps: 10000
  episodes: 5
  deterministic: true
seeds: [0, 1, 2, 3, 4]
profiles:
  smoke: {train.total_steps: 6144, eval.every_steps: 3072, eval.episodes: 2, seeds: [0, 1]}
  short: {train.total_steps: 100000}     # breakit-cartpole's short budget: equal environment steps
  full: {train.total_steps: 500000, eval.every_steps: 25000, eval.episodes: 10, seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
variants:
  one_epoch: {algo.epochs: 1}            # each transition used once, as in A2C
