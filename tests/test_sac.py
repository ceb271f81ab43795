"""SAC (chapter 10): the learner's loop, its spec checks and a bit-exact resume with its buffer."""

import copy
import io

import pytest
import torch
import yaml

from acbook.experiments.spec import SpecError, parse_spec, resolve
from acbook.learners.sac import SAC

torch.set_num_threads(1)


def spec_dict(env_id="Pendulum-v1", num_envs=2, total=200, **algo):
    return {
        "id": "test-sac", "seeds": [0], "train": {"total_steps": total},
        "env": {"id": env_id, "num_envs": num_envs},
        "algo": {"name": "sac", "batch_size": 16, "buffer_size": 400, "learning_starts": 40, **algo},
        "network": {"hidden": [32, 32], "activation": "relu"},
        "profiles": {"smoke": {}, "short": {}, "full": {}},
    }


def make(seed=0, **kw):
    return SAC(resolve(parse_spec(yaml.safe_dump(spec_dict(**kw))), "smoke"), seed)


def test_random_actions_until_learning_starts_then_the_actor():
    lrn = make(utd=0.5)
    first = [lrn.update() for _ in range(19)]  # 2 envs x 19 = 38 env steps: random, no learning
    assert all(set(m) == {"buffer"} for m in first)
    lrn.update()  # the 20th action is random too (38 < 40); learning starts after it
    acts = lrn.buffer.actions[:20].reshape(-1)
    assert acts.min() >= -2.0 and acts.max() <= 2.0 and acts.std() > 0.8  # uniform on [-2, 2]: std 1.15
    m = lrn.update()
    assert {"critic_loss", "actor_loss", "q", "entropy", "alpha"} <= set(m)


def test_gradient_steps_per_update_are_utd_times_num_envs(monkeypatch):
    for utd, expected in ((1.0, 2), (0.25, 0.5), (2.0, 4)):
        lrn = make(utd=utd, learning_starts=0)
        calls = []
        real = lrn.gradient_step
        monkeypatch.setattr(lrn, "gradient_step", lambda: calls.append(1) or real())
        for _ in range(8):
            lrn.update()
        assert len(calls) == expected * 8, utd


def test_targets_follow_the_critics_by_polyak_averaging():
    lrn = make(learning_starts=0, tau=0.5, utd=0.5)  # one gradient step per update
    before = {k: v.clone() for k, v in lrn.target.state_dict().items()}
    lrn.update()
    for k, t in lrn.target.state_dict().items():
        c = lrn.critic.state_dict()[k]
        assert torch.allclose(t, 0.5 * before[k] + 0.5 * c, atol=1e-6), k


def test_fixed_alpha_stays_and_auto_alpha_moves():
    fixed = make(learning_starts=0, alpha=0.2)
    for _ in range(5):
        m = fixed.update()
    assert m["alpha"] == pytest.approx(0.2) and fixed.temperature.opt is None
    auto = make(learning_starts=0, alpha="auto", utd=1.0)
    for _ in range(5):
        m = auto.update()
    assert m["alpha"] != pytest.approx(1.0) and auto.temperature.target_entropy == -1.0  # Pendulum: |A| = 1


def test_deterministic_evaluation_uses_tanh_of_the_mean():
    lrn = make()
    obs = torch.randn(3, 3)
    with torch.no_grad():
        d = lrn.actor(obs)
        expected = 2.0 * torch.tanh(d.mean)  # Pendulum's bounds are [-2, 2]
    assert torch.allclose(torch.as_tensor(lrn.act(obs, True, None)), expected)


def test_resume_with_the_buffer_restored_in_place_is_bit_exact():
    full = make(seed=4, learning_starts=10)
    m_full = [full.update() for _ in range(30)]
    first = make(seed=4, learning_starts=10)
    m1 = [first.update() for _ in range(15)]
    buf = io.BytesIO()
    torch.save(first.state_dict(), buf)
    arrays = {k: v.clone() for k, v in first.arrays().items()}  # what the runner writes to files
    buf.seek(0)
    second = make(seed=9, learning_starts=10)
    for k, dst in second.arrays().items():  # read back in place, as the runner does
        dst.copy_(arrays[k])
    second.load_state_dict(torch.load(buf, weights_only=False))
    m2 = [second.update() for _ in range(15)]
    assert m1 + m2 == m_full
    assert second.evaluate(2, deterministic=True) == full.evaluate(2, deterministic=True)


@pytest.mark.parametrize("algo,path,msg", [
    ({"batch_size": 500}, "algo.batch_size", "500 is larger than algo.buffer_size = 400"),
    ({"learning_starts": 1000}, "algo.learning_starts", "more than train.total_steps = 200"),
    ({"tau": 1.5}, "algo.tau", "must be in (0, 1]"),
    ({"tau": 0}, "algo.tau", "> 0"),
    ({"alpha": -1}, "algo.alpha", ""),
    ({"alpha": "learned"}, "algo.alpha", ""),
    ({"hidden_dtype": "float16"}, "algo.hidden_dtype", "float32"),
])
def test_bad_sac_specs_name_the_key(algo, path, msg):
    with pytest.raises(SpecError) as e:
        resolve(parse_spec(yaml.safe_dump(spec_dict(**algo))), "smoke")
    assert any(p.startswith(path) and msg in m for p, m in e.value.errors), e.value.errors


def test_sac_refuses_discrete_actions():
    with pytest.raises(SpecError) as e:
        resolve(parse_spec(yaml.safe_dump(spec_dict("CartPole-v1"))), "smoke")
    assert any(p == "env.id" and "SAC here is for continuous" in m for p, m in e.value.errors), e.value.errors



@pytest.mark.parametrize("twin", [True, False])
def test_twin_false_puts_the_first_critic_alone_in_the_target_and_the_actor_loss(twin):
    lrn = make(learning_starts=0, utd=0.5, actor_lr=1e-30, gamma=0.9, alpha=0.3, twin=twin)
    for _ in range(3):
        lrn.update()
    gen_state = lrn.generator.get_state()
    critic_before, target_before = copy.deepcopy(lrn.critic), copy.deepcopy(lrn.target)
    m = lrn.gradient_step()
    lrn.generator.set_state(gen_state)  # replay the step's draws: the batch, a' at s', a at s
    b = lrn.buffer.sample(16, lrn.generator)
    with torch.no_grad():
        a_next, logp_next = lrn.actor(b.next_obs).rsample_and_log_prob(lrn.generator)
        act, _ = lrn.actor(b.obs).rsample_and_log_prob(lrn.generator)  # actor_lr ≈ 0: the same actor
        qn = target_before(b.next_obs, a_next)
        q_next = torch.minimum(qn[0], qn[1]) if twin else qn[0]
        y = b.rewards + 0.9 * (~b.terminated).float() * (q_next - 0.3 * logp_next)  # by hand
        loss = ((critic_before(b.obs, b.actions) - y) ** 2).mean(-1).sum()
        q_now = lrn.critic(b.obs, act)  # the actor's loss sees the critics after their step
        q_actor = torch.minimum(q_now[0], q_now[1]) if twin else q_now[0]
    assert (qn[0] - qn[1]).abs().min() > 1e-3  # the critics differ: min(Q1, Q2) is not Q1
    assert m["critic_loss"] == pytest.approx(loss.item(), rel=1e-5)
    assert m["q"] == pytest.approx(q_actor.mean().item(), rel=1e-5, abs=1e-6)


def test_bfloat16_hidden_matmuls_learn_reproducibly_with_float32_parameters():
    runs = []
    for _ in range(2):
        lrn = make(learning_starts=0, hidden_dtype="bfloat16")
        runs.append([lrn.update() for _ in range(5)])
    assert runs[0] == runs[1]  # a seed fixes the result
    assert all(p.dtype == torch.float32 for p in lrn.critic.parameters())
    assert lrn.critic.hidden_dtype == lrn.target.hidden_dtype == lrn.actor.hidden_dtype == torch.bfloat16
    assert make().critic.hidden_dtype == torch.float32  # the default


def test_twin_defaults_to_true():
    assert make().config.twin is True


def test_a_non_finite_loss_stops_the_update_that_made_it():
    lrn = make(critic_lr=1e30)
    with pytest.raises(FloatingPointError, match=r"^update \d+: (critic|actor)_loss is nan$"):
        for _ in range(100):
            lrn.update()
    assert lrn.updates == 20   # the first update that learns (learning_starts: 40 env steps of 2 envs)
    lrn.close()
