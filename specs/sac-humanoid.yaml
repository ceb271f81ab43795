id: sac-humanoid
description: >
  SAC on Humanoid-v5 with the SAC paper's settings: 2 x 256 ReLU actor and twin critics, batch
  256, learning rate 3e-4, a 1M-transition replay buffer, tau 0.005, gamma 0.99, the entropy
  temperature learned towards -|A|, one gradient step per env step, 5000 random steps first.
  The hidden layers' matmuls run in bfloat16 (parameters, output layers and losses in float32).
env:
  id: Humanoid-v5
  num_envs: 1
  vectorization: sync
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
  hidden_dtype: bfloat16
network:
  hidden: [256, 256]
  activation: relu
train:
  total_steps: 1000000
  threads: 1               # one core per run, seeds side by side: two such runs did 2 x 77 updates/s, one run on both cores 95
  checkpoint_every: 20000
  log_every: 1000
eval:
  every_steps: 10000
  episodes: 5
  deterministic: true
seeds: [0, 1, 2]
profiles:
  smoke: {train.total_steps: 300, algo.learning_starts: 100, algo.buffer_size: 1000, algo.batch_size: 32, train.log_every: 50, train.checkpoint_every: 100, eval.every_steps: 150, eval.episodes: 1, env.max_episode_steps: 50, seeds: [0]}
  short: {train.total_steps: 200000}
  full: {train.device: auto}   # 1M steps; a GPU where there is one (Ray asks for it)
variants:
  float32: {algo.hidden_dtype: float32}   # for a CPU that emulates bfloat16 (no AMX or AVX512-BF16): acbook run says so
report: book/reports/experiment.md   # acbook report SPEC --profile P
