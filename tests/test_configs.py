"""Learners built from their configs in Python, without a spec file: the same run as from the
spec that holds those configs, the settings checked once when built, and the configs torch-free."""

import subprocess
import sys

import pydantic
import pytest
import torch
import yaml

from acbook.configs import EnvConfig, NetworkConfig
from acbook.experiments.spec import parse_spec, resolve
from acbook.experiments.spec.algos import ALGORITHMS, learner_class
from acbook.learners.a2c import A2CConfig, ActorCritic
from acbook.learners.ppo import PPO, PPOConfig
from acbook.learners.sac import SAC, SACConfig

torch.set_num_threads(1)


def spec_of(algo: dict, env: dict, network: dict, total: int):
    return resolve(parse_spec(yaml.safe_dump({
        "id": "t", "seeds": [0], "env": env, "algo": algo, "network": network, "train": {"total_steps": total},
        "profiles": {"smoke": {}, "short": {}, "full": {}}})), "smoke")


CASES = {
    "ppo": (PPO, {"name": "ppo", "rollout_steps": 16, "epochs": 2, "minibatch_size": 16},
            {"id": "CartPole-v1", "num_envs": 2}, {"hidden": [16]}, 96),
    "sac": (SAC, {"name": "sac", "batch_size": 8, "buffer_size": 200, "learning_starts": 20},
            {"id": "Pendulum-v1", "num_envs": 2}, {"hidden": [16], "activation": "relu"}, 60),
    "actor_critic": (ActorCritic, {"name": "actor_critic", "rollout_steps": 4, "advantage": "gae"},
                     {"id": "CartPole-v1", "num_envs": 2}, {"hidden": [16]}, 64),
}


def same_state(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same_state(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same_state(x, y) for x, y in zip(a, b))
    if isinstance(a, torch.Tensor):
        return torch.equal(a, b)
    return type(a) is type(b) and (a == b if not hasattr(a, "__array__") else bool((a == b).all()))


@pytest.mark.parametrize("name", CASES)
def test_a_learner_from_configs_trains_as_the_one_from_its_spec(name):
    cls, algo, env, network, total = CASES[name]
    spec = spec_of(algo, env, network, total)
    config = cls.Config(**{k: v for k, v in algo.items() if k != "name"})
    assert config == spec.algo   # the spec's algo section is the learner's config
    from_spec = cls(spec, 3)
    from_configs = cls(config, seed=3, env=EnvConfig(**env), network=NetworkConfig(**network), total_steps=total)
    assert from_spec.spec is spec and from_configs.spec is None
    assert from_configs.env_config == spec.env and from_configs.network_config == spec.network
    for lrn in (from_spec, from_configs):
        lrn.learn(total)
        assert lrn.env_steps >= total
    assert from_spec.pop_episodes() == from_configs.pop_episodes()
    a, b = from_spec.state_dict(), from_configs.state_dict()
    for d in (a, b):   # the env's pickle holds RNGs no step draws from (its spaces'), seeded by the OS
        d["loop"].pop("env")
    assert same_state(a, b)
    assert from_spec.update() == from_configs.update()
    assert from_spec.evaluate(2, True) == from_configs.evaluate(2, True)
    for lrn in (from_spec, from_configs):
        lrn.close()


def test_a_few_lines_train_ppo_with_the_defaults_of_its_env_and_network():
    lrn = PPO(PPOConfig(rollout_steps=16, minibatch_size=32, epochs=1), seed=0, env="CartPole-v1")
    assert lrn.env_config == EnvConfig(id="CartPole-v1") and lrn.network_config == NetworkConfig()
    assert lrn.total_steps is None
    assert lrn.learn(256) is lrn and lrn.env_steps == 256 and lrn.updates == 2
    assert lrn.total_steps == 256   # the first learn() gave the budget the schedule decays over
    assert lrn.learning_rate() == 0.0
    assert len(lrn.evaluate(3, deterministic=True)) == 3
    lrn.close()


def test_the_linear_schedule_needs_a_budget():
    lrn = PPO(PPOConfig(rollout_steps=16, minibatch_size=16, epochs=1), seed=0, env=EnvConfig(id="CartPole-v1", num_envs=1))
    with pytest.raises(ValueError, match="pass total_steps= or train with learn"):
        lrn.update()
    lrn.close()
    lrn = PPO(PPOConfig(rollout_steps=16, minibatch_size=16, epochs=1, lr_schedule="constant"), seed=0,
              env=EnvConfig(id="CartPole-v1", num_envs=1))
    assert lrn.update()["lr"] == 3e-4   # a constant rate needs none
    lrn.close()


def test_settings_are_checked_when_the_configs_and_the_learner_are_built():
    with pytest.raises(pydantic.ValidationError, match="lr"):
        PPOConfig(lr=-1.0)
    with pytest.raises(pydantic.ValidationError, match="rollout_stepz"):
        PPOConfig(rollout_stepz=8)
    with pytest.raises(pydantic.ValidationError, match="unknown environment id 'CartPol-v1'"):
        EnvConfig(id="CartPol-v1")
    two = EnvConfig(id="CartPole-v1", num_envs=2)
    with pytest.raises(ValueError, match=r"^algo.minibatch_size: 7 does not divide the batch env.num_envs × "
                                         r"algo.rollout_steps = 2 × 16 = 32$"):
        PPO(PPOConfig(rollout_steps=16, minibatch_size=7), seed=0, env=two)
    with pytest.raises(ValueError, match="env.id: CartPole-v1 has Discrete actions"):
        SAC(SACConfig(), seed=0, env=two)
    with pytest.raises(ValueError, match="algo.learning_starts: 5000 is more than train.total_steps = 100"):
        SAC(SACConfig(), seed=0, env="Pendulum-v1", total_steps=100)
    with pytest.raises(ValueError, match=r"^algo.name: PPO runs 'ppo', got 'sac'$"):
        PPO(SACConfig(), seed=0, env="Pendulum-v1")
    with pytest.raises(TypeError, match="pass env="):
        PPO(PPOConfig(), 0)
    spec = spec_of(*CASES["ppo"][1:])
    with pytest.raises(TypeError, match="a spec holds env and network"):
        PPO(spec, 0, env=two)
    with pytest.raises(ValueError, match=r"^algo.name: SAC runs 'sac', got 'ppo'$"):
        SAC(spec, 0)


def test_the_registry_holds_the_learner_classes_and_their_configs():
    assert {name: (a.section, a.learner) for name, a in ALGORITHMS.items()} == {
        "actor_critic": (A2CConfig, ActorCritic), "ppo": (PPOConfig, PPO), "sac": (SACConfig, SAC)}
    for name, a in ALGORITHMS.items():
        assert learner_class(name) is a.learner and a.learner.Config is a.section
        assert a.section().name == name   # algo.name, the spec's discriminator, is the config's default


def test_the_configs_are_torch_free():
    code = ("import sys; import acbook.configs, acbook.learners.configs; "
            "acbook.learners.configs.PPOConfig(); print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
