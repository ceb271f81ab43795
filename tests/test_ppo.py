"""PPO (chapter 9): the details that make it work, each where a test can see it."""

import io
import math

import numpy as np
import pytest
import torch

import test_actor_critic  # noqa: F401  (registers the AcbookTestChain envs)
from acbook.configs import EnvConfig, NetworkConfig
from acbook.experiments.spec import SpecError, parse_spec, resolve
from acbook.learners.ppo import PPO, PPOConfig, normalized

torch.set_num_threads(1)


def spec_dict(env_id="CartPole-v1", num_envs=2, **algo):
    return {
        "id": "test-ppo", "seeds": [0], "train": {"total_steps": 256},
        "env": {"id": env_id, "num_envs": num_envs},
        "algo": {"name": "ppo", "rollout_steps": 16, "epochs": 2, "minibatch_size": 8, **algo},
        "network": {"hidden": [16, 16]},
        "profiles": {"smoke": {}, "short": {}, "full": {}},
    }


def make(env_id="CartPole-v1", seed=0, num_envs=2, **algo):
    return PPO(resolve(parse_spec(__import__("yaml").safe_dump(spec_dict(env_id, num_envs, **algo))), "smoke"), seed)


def test_orthogonal_init_gains_and_state_independent_log_std():
    lrn = make("Pendulum-v1")
    actor = [m for m in lrn.net.actor if isinstance(m, torch.nn.Linear)]
    critic = [m for m in lrn.net.critic if isinstance(m, torch.nn.Linear)]
    for layer, gain in [(actor[0], math.sqrt(2)), (actor[-1], 0.01), (critic[-1], 1.0)]:
        w = layer.weight.detach().double()
        rows, cols = w.shape  # orthogonal: W W^T = gain^2 I on the smaller side
        gram = w @ w.T if rows <= cols else w.T @ w
        assert torch.allclose(gram, gain ** 2 * torch.eye(min(rows, cols), dtype=torch.float64), atol=1e-5)
        assert torch.all(layer.bias == 0)
    d1, d2 = lrn.net.dist(torch.zeros(1, 3)), lrn.net.dist(torch.ones(5, 3))
    assert torch.equal(d1.log_std[0], d2.log_std[3]) and torch.all(d1.log_std == 0)  # init 0, no state in it
    lrn.close()


def test_adam_eps_and_linear_learning_rate_to_zero():
    lrn = make(lr=0.01, lr_schedule="linear")  # 256 steps / (2 x 16) = 8 updates planned
    assert lrn.opt.defaults["eps"] == 1e-5 and lrn.total_updates == 8
    lrs = [lrn.update()["lr"] for _ in range(8)]
    assert lrs == pytest.approx([0.01 * (1 - k / 8) for k in range(8)])
    assert make(lr=0.01, lr_schedule="constant").learning_rate() == 0.01


def test_gradient_norm_is_clipped_globally():
    lrn = make(max_grad_norm=1e-3, epochs=1, minibatch_size=32)
    seen = []
    orig = torch.nn.utils.clip_grad_norm_

    def spy(params, max_norm, *a, **k):
        params = list(params)
        norm = orig(params, max_norm, *a, **k)
        seen.append(float(torch.sqrt(sum(p.grad.pow(2).sum() for p in params))))
        return norm

    torch.nn.utils.clip_grad_norm_ = spy
    try:
        lrn.update()
    finally:
        torch.nn.utils.clip_grad_norm_ = orig
    assert seen and all(n <= 1e-3 * (1 + 1e-4) for n in seen)


def test_actions_are_stored_unclipped():
    lrn = make("Pendulum-v1")
    with torch.no_grad():
        lrn.net.log_std.fill_(2.0)
    b = lrn.loop.collect(lrn.net.dist, 16, lrn.generator)
    assert b.actions.abs().max() > 2.0  # Pendulum's bound is 2: the buffer keeps the sample
    lrn.close()


def test_gae_bootstraps_on_truncation_not_on_termination():
    # AcbookTestChain-v0 terminates after 3 steps; with max_episode_steps 2 it is truncated instead
    lrn = make("AcbookTestChain-v0", num_envs=1, gamma=0.5, lam=1.0, epochs=1, minibatch_size=16)
    b = lrn.loop.collect(lrn.net.dist, 16, lrn.generator)
    assert b.terminated.any() and not b.truncated.any()
    t = int(torch.nonzero(b.terminated[:, 0])[0])
    with torch.no_grad():
        v = lrn.net.value(b.obs)
    from acbook.returns import gae
    adv, _ = gae(b.rewards, v, b.terminated, b.truncated, gamma=0.5, lam=1.0)
    assert adv[t, 0].item() == pytest.approx(1.0 - v[t, 0].item(), abs=1e-6)  # r - V(s_t): no bootstrap
    d = spec_dict("AcbookTestChain-v0", 1, gamma=0.5, lam=1.0)
    d["env"]["max_episode_steps"] = 2
    trunc = PPO(resolve(parse_spec(__import__("yaml").safe_dump(d)), "smoke"), 0)
    b = trunc.loop.collect(trunc.net.dist, 16, trunc.generator)
    t = int(torch.nonzero(b.truncated[:, 0])[0])
    with torch.no_grad():
        v = trunc.net.value(b.obs)
    adv, _ = gae(b.rewards, v, b.terminated, b.truncated, gamma=0.5, lam=1.0)
    assert adv[t, 0].item() == pytest.approx(1.0 + 0.5 * v[t + 1, 0].item() - v[t, 0].item(), abs=1e-6)
    assert not b.mask[t + 1, 0]  # the autoreset step after it is masked


def test_minibatch_advantage_normalization_ignores_masked_steps():
    adv = torch.tensor([1.0, 2.0, 3.0, 100.0])
    mask = torch.tensor([True, True, True, False])
    out = normalized(adv, mask)
    ref = (np.array([1.0, 2.0, 3.0]) - 2.0) / (np.std([1.0, 2.0, 3.0], ddof=1) + 1e-8)
    assert np.allclose(out[:3].numpy(), ref) and out[3] == 0


def test_target_kl_stops_the_epochs_early():
    full = make(lr=0.05, epochs=8, lr_schedule="constant").update()
    stopped = make(lr=0.05, epochs=8, lr_schedule="constant", target_kl=1e-6).update()
    assert full["epochs"] == 8 and stopped["epochs"] == 1


def test_update_metrics_and_resume_is_bit_exact():
    full = make(seed=3)
    m_full = [full.update() for _ in range(4)]
    first = make(seed=3)
    m1 = [first.update() for _ in range(2)]
    buf = io.BytesIO()
    torch.save(first.state_dict(), buf)
    buf.seek(0)
    second = make(seed=11)
    second.load_state_dict(torch.load(buf, weights_only=False))
    m2 = [second.update() for _ in range(2)]
    assert m1 + m2 == m_full
    assert set(m_full[0]) == {"policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac",
                              "explained_variance", "lr", "epochs", "valid_frac"}
    assert second.evaluate(2, deterministic=True) == full.evaluate(2, deterministic=True)


@pytest.mark.parametrize("algo,path,msg", [
    ({"minibatch_size": 7}, "algo.minibatch_size", "7 does not divide the batch env.num_envs × algo.rollout_steps = 2 × 16 = 32"),
    ({"clip_eps": 0}, "algo.clip_eps", "> 0"),
    ({"epochs": 0}, "algo.epochs", "> 0"),
])
def test_bad_ppo_specs_name_the_key(algo, path, msg):
    with pytest.raises(SpecError) as e:
        resolve(parse_spec(__import__("yaml").safe_dump(spec_dict(**algo))), "smoke")
    assert any(p.endswith(path) and msg in m for p, m in e.value.errors), e.value.errors


def test_discrete_and_continuous_actions_update_finitely():
    for env_id in ("CartPole-v1", "Pendulum-v1"):
        lrn = make(env_id)
        m = lrn.update()
        assert all(np.isfinite(v) for v in m.values()), m
        lrn.close()


def test_epoch_log_leaves_the_run_unchanged():
    plain, logged = make(seed=5, epochs=3), make(seed=5, epochs=3)
    logged.epoch_log = []
    m_plain = [plain.update() for _ in range(3)]
    m_logged = [logged.update() for _ in range(3)]
    assert m_plain == m_logged
    for p, q in zip(plain.net.parameters(), logged.net.parameters()):
        assert torch.equal(p, q)
    assert plain.evaluate(1, deterministic=True) == logged.evaluate(1, deterministic=True)
    assert plain.epoch_log is None
    assert [e["epoch"] for e in logged.epoch_log] == [0, 1, 2, 3] * 3  # before, then per epoch


def test_epoch_log_matches_a_direct_count_on_the_batch():
    lrn = make("Pendulum-v1", seed=2, epochs=4, lr=0.01, clip_eps=0.05, lr_schedule="constant")
    lrn.epoch_log = []
    seen = []
    collect = lrn.loop.collect

    def spy(*args, **kw):
        seen.append(collect(*args, **kw))
        return seen[-1]

    lrn.loop.collect = spy
    lrn.update()
    b, last = seen[0], lrn.epoch_log[-1]
    with torch.no_grad():  # the final net against the logged old log-probs, in float64 numpy
        logp = lrn.net.dist(b.states.reshape(32, -1)).log_prob(b.actions.reshape(32, -1))
    mask = b.mask.reshape(32).numpy()
    w = np.exp(logp.double().numpy() - b.log_probs.reshape(32).double().numpy())[mask]
    assert np.allclose(last["ratio"].double().numpy(), w, rtol=1e-5)
    assert last["clip_frac"] == pytest.approx(np.mean(np.abs(w - 1) > 0.05))
    assert last["approx_kl"] == pytest.approx(np.mean(w - 1 - np.log(w)), rel=1e-4, abs=1e-7)
    assert last["ratio_std"] == pytest.approx(np.std(w, ddof=1), rel=1e-4)
    assert last["ratio_max"] == pytest.approx(w.max(), rel=1e-5)
    first = lrn.epoch_log[0]  # before any step the policy is the collecting one: w = 1
    assert torch.allclose(first["ratio"], torch.ones_like(first["ratio"]), atol=1e-5)
    assert first["clip_frac"] == 0 and 0 < last["clip_frac"]  # the steps moved some ratios out


def test_train_threads_while_learning_and_one_thread_while_collecting(tmp_path):
    from acbook.experiments.run import run_seed

    d = spec_dict()
    d["train"] = {"total_steps": 64, "threads": 2}
    spec = resolve(parse_spec(__import__("yaml").safe_dump(d)), "smoke")
    seen = {"collect": set(), "learn": set()}
    lrn = PPO(spec, 0)
    policy = lrn.net.dist
    torch.set_num_threads(2)
    try:
        def spy(obs):
            seen["collect"].add(torch.get_num_threads())
            return policy(obs)
        lrn.loop.collect(spy, 4, lrn.generator)
        seen["learn"].add(torch.get_num_threads())     # put back after collecting
    finally:
        torch.set_num_threads(1)
        lrn.close()
    assert seen == {"collect": {1}, "learn": {2}}
    before = torch.get_num_threads()
    assert run_seed(spec, 0, profile="smoke", results=tmp_path, progress=False).status == "finished"
    assert torch.get_num_threads() == before            # the runner puts the caller's threads back


def test_bfloat16_learning_phase_float32_collection():
    """hidden_dtype bfloat16: the rollout is sampled in float32 (batches of N), log π_old is
    recomputed in the learning arithmetic, so every ratio starts at 1; the run stays seeded."""
    lrn = make("Pendulum-v1", seed=3, hidden_dtype="bfloat16")
    assert lrn.net.hidden_dtype == torch.bfloat16 and make().net.hidden_dtype == torch.float32  # the default
    seen = []
    policy = lrn.policy

    def spy(obs):
        d = policy(obs)
        seen.append(torch.equal(d.mean, lrn.net.dist(obs, dtype=torch.float32).mean))
        return d

    lrn.epoch_log = []
    collect = lrn.loop.collect
    lrn.loop.collect = lambda _p, *a, **k: collect(spy, *a, **k)
    m = lrn.update()
    assert seen and all(seen) and all(np.isfinite(v) for v in m.values())
    first = lrn.epoch_log[0]["ratio"]
    assert torch.allclose(first, torch.ones_like(first), atol=1e-6)
    again = make("Pendulum-v1", seed=3, hidden_dtype="bfloat16")
    assert again.update() == make("Pendulum-v1", seed=3, hidden_dtype="bfloat16").update()


def test_hidden_dtype_is_float32_or_bfloat16():
    with pytest.raises(SpecError) as e:
        resolve(parse_spec(__import__("yaml").safe_dump(spec_dict(hidden_dtype="float16"))), "smoke")
    assert any(p.endswith("algo.hidden_dtype") for p, _ in e.value.errors), e.value.errors


def test_a_non_finite_loss_stops_the_update_that_made_it():
    config = PPOConfig(rollout_steps=16, epochs=2, minibatch_size=8, lr_schedule="constant")
    lrn = PPO(config.model_copy(update={"lr": float("inf")}), seed=0, env=EnvConfig(id="CartPole-v1", num_envs=2),
              network=NetworkConfig(hidden=[16, 16]))   # model_copy: a value validation would refuse
    with pytest.raises(FloatingPointError, match=r"^update 1: (policy|value)_loss is nan$"):
        lrn.update()   # the first Adam step makes the parameters nan; the later minibatches' losses show it
    lrn.close()
