"""Learners: one module per algorithm (a2c, ppo, sac), each one readable loop on the
shared parts here (rollout, evaluation, episode statistics, RNG, checkpoints), each with its
settings in ``configs`` (A2CConfig, PPOConfig, SACConfig). See chapter 8."""
