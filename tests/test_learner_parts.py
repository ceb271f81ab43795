"""The parts every learner shares: the env loop's autoreset mask on a real vector env, the
evaluator's independence from training, the learner's own RNG, the registry, the contract."""

import numpy as np
import pytest
import torch

from acbook.experiments.spec import Spec
from acbook.experiments.spec.algos import ALGORITHMS, learner_class
from acbook.learners.base import Learner, resolve_device
from acbook.learners.rng import derived_seed, seeded
from acbook.learners.rollout import EnvLoop
from acbook.nets import ActorCriticNet
from acbook.returns import autoreset_mask


def env_spec(**kw):
    return Spec.model_validate({
        "id": "t", "env": {"id": "CartPole-v1", "num_envs": 3, "max_episode_steps": 4, **kw},
        "algo": {"name": "actor_critic"}, "train": {"total_steps": 100}, "seeds": [0]}).env


class Uniform:
    """A policy that picks actions 0/1 with equal probability (a Categorical over 2 logits)."""

    def __call__(self, obs):
        from acbook.distributions import Categorical
        return Categorical(torch.zeros(obs.shape[0], 2))


def test_rollout_mask_is_false_exactly_after_each_episode_end_on_a_real_vector_env():
    loop = EnvLoop(env_spec(), seed=3, gamma=0.99, device=torch.device("cpu"))
    gen = torch.Generator().manual_seed(0)
    b1 = loop.collect(Uniform(), 6, gen)
    b2 = loop.collect(Uniform(), 6, gen)  # across the rollout boundary
    te = torch.cat([b1.terminated, b2.terminated])
    tr = torch.cat([b1.truncated, b2.truncated])
    mask = torch.cat([b1.mask, b2.mask])
    done = (te | tr).numpy()
    assert tr.any()  # the 4-step limit cuts episodes inside the rollouts
    # written out here: step t is a dummy iff step t-1 ended that env's episode
    expected = np.ones_like(done)
    expected[1:] = ~done[:-1]
    assert np.array_equal(mask.numpy(), expected)
    assert torch.equal(mask, autoreset_mask(te, tr))
    rewards = torch.cat([b1.rewards, b2.rewards])
    assert torch.all(rewards[~mask] == 0) and torch.all(rewards[mask] == 1)  # CartPole pays 1 per real step
    # the dummy step's observation is the reset one: the env's first obs lies in [-0.05, 0.05]
    states = torch.cat([b1.states, b2.states])
    after_dummy = states[1:][~mask[:-1]]
    assert after_dummy.numel() and after_dummy.abs().max() <= 0.05
    loop.close()


def test_rollout_records_the_log_prob_of_the_unclipped_action():
    spec = Spec.model_validate({"id": "t", "env": {"id": "Pendulum-v1", "num_envs": 2},
                                "algo": {"name": "actor_critic"}, "train": {"total_steps": 10}, "seeds": [0]})
    loop = EnvLoop(spec.env, seed=0, gamma=0.99, device=torch.device("cpu"))
    net = seeded(0, lambda: ActorCriticNet(loop.env.single_observation_space, loop.env.single_action_space,
                                            log_std_init=1.5))
    b = loop.collect(net.dist, 8, torch.Generator().manual_seed(1))
    assert b.actions.abs().max() > 2.0  # beyond Pendulum's bound: stored unclipped
    with torch.no_grad():
        assert torch.allclose(b.log_probs, net.dist(b.states).log_prob(b.actions))
    assert np.abs(loop.env_action(b.actions[0])).max() <= 2.0
    loop.close()


def test_seeded_init_leaves_the_global_rng_alone_and_repeats():
    torch.manual_seed(123)
    before = torch.get_rng_state()
    a = seeded(5, lambda: torch.randn(4))
    assert torch.equal(torch.get_rng_state(), before)
    assert torch.equal(a, seeded(5, lambda: torch.randn(4)))
    assert derived_seed(7, 1, 0) == derived_seed(7, 1, 0) != derived_seed(7, 1, 1)


def test_registry_refuses_an_unknown_algo_name_listing_the_known_ones():
    with pytest.raises(KeyError) as e:
        learner_class("ppo2")
    assert "no learner registered for algo 'ppo2'" in str(e.value)
    for name in ALGORITHMS:
        assert name in str(e.value)


def test_every_registered_learner_follows_the_contract():
    for name in ALGORITHMS:
        cls = learner_class(name)
        for method in ("update", "pop_episodes", "evaluate", "state_dict", "load_state_dict", "close"):
            assert callable(getattr(cls, method, None)), (name, method)
    spec = Spec.model_validate({"id": "t", "env": {"id": "CartPole-v1", "num_envs": 2},
                                "algo": {"name": "actor_critic"}, "train": {"total_steps": 10}, "seeds": [0]})
    lrn = learner_class("actor_critic")(spec, 0)
    assert isinstance(lrn, Learner) and lrn.env_steps == 0 and lrn.updates == 0
    lrn.close()


def test_device_names():
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type in ("cpu", "cuda")
    if not torch.cuda.is_available():
        with pytest.raises(RuntimeError, match="train.device: 'cuda'"):
            resolve_device("cuda")
