id: inverted-pendulum-ac
description: >
  The chapter 8 actor-critic with continuous actions: InvertedPendulum-v5 (MuJoCo), a diagonal
  Gaussian policy with a state-independent log-std, actions clipped to [-3, 3] only when stepping
  the env. Observations normalized (statistics frozen for evaluation).
env:
  id: InvertedPendulum-v5
  num_envs: 8
  normalize_obs: true
algo:
  name: actor_critic
  gamma: 0.99
  rollout_steps: 16
  nstep: 16
  advantage: gae
  lam: 0.95
  actor_lr: 0.001
  critic_lr: 0.003
  max_grad_norm: 0.5
network:
  hidden: [64, 64]
  log_std_init: 0.0
train:
  total_steps: 100000
eval:
  every_steps: 10000
  episodes: 5
seeds: [0, 1, 2, 3, 4]
profiles:
  smoke: {train.total_steps: 1024, train.log_every: 4, eval.every_steps: 512, eval.episodes: 2, seeds: [0, 1]}
  short: {train.total_steps: 100000}
  full: {train.total_steps: 500000, eval.episodes: 10}
report: book/reports/experiment.md   # acbook report SPEC --profile P
