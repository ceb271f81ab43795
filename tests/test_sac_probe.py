"""SAC's critic probe (chapter 10's twin-critic measurement): its soft Monte Carlo return, that it
leaves the training run alone, and the runner's probes.csv beside updates.csv."""

import gymnasium as gym
import pytest
import torch
import yaml

from acbook.experiments.run import run_seed
from acbook.experiments.spec import parse_spec, resolve
from acbook.experiments.stats import load_runs
from acbook.experiments.store import read_csv, read_json
from acbook.learners import sac as sac_module
from acbook.learners.rng import derived_seed, generator
from acbook.learners.sac import SAC, q_probe

torch.set_num_threads(1)


def spec(total=120, **algo):
    d = {"id": "test-sac-probe", "seeds": [0], "train": {"total_steps": total, "checkpoint_every": 50},
         "env": {"id": "Pendulum-v1", "num_envs": 1},
         "algo": {"name": "sac", "batch_size": 16, "buffer_size": 400, "learning_starts": 40, **algo},
         "network": {"hidden": [16, 16], "activation": "relu"},
         "eval": {"every_steps": 60, "episodes": 1},
         "profiles": {"smoke": {}, "short": {}, "full": {}}}
    return resolve(parse_spec(yaml.safe_dump(d)), "smoke")


def test_the_soft_return_is_a_plain_rollout_of_the_actor_from_the_reset_state(monkeypatch):
    """One state, a short horizon: the probe's G against a loop over an unwrapped Pendulum (no
    vector env, no time limit, no masks), the same actor and the same generator's draws."""
    monkeypatch.setattr(sac_module, "PROBE_STATES", 1)
    monkeypatch.setattr(sac_module, "PROBE_HORIZON", 30)
    lrn = SAC(spec(probe_every=0), 0)
    lrn.learn(60)  # past learning_starts: the critics and α have moved from their start
    row = q_probe(lrn)

    env = gym.make("Pendulum-v1").unwrapped
    o, _ = env.reset(seed=10_000)
    gen = generator(derived_seed(0, 2, lrn.env_steps), lrn.device)
    gamma, alpha = lrn.config.gamma, float(lrn.temperature.alpha)
    with torch.no_grad():
        s = torch.as_tensor(o, dtype=torch.float32)[None]
        a = lrn.actor(s).sample(gen)
        q1, q2 = lrn.critic(s, a)[:, 0].tolist()
        G = 0.0
        for k in range(30):
            o, r, *_ = env.step(a[0].numpy())
            G += gamma ** k * float(r)
            if k < 29:
                a, logp = lrn.actor(torch.as_tensor(o, dtype=torch.float32)[None]).rsample_and_log_prob(gen)
                G -= gamma ** (k + 1) * alpha * float(logp[0])
    assert abs(row["soft_return"] - G) < 1e-4 * max(1.0, abs(G))
    assert abs(row["q1"] - q1) < 1e-6 and abs(row["q2"] - q2) < 1e-6
    assert abs(row["q_min"] - min(q1, q2)) < 1e-6 and row["alpha"] == alpha
    assert row["env_step"] == lrn.env_steps


def test_probes_leave_the_training_run_alone(monkeypatch):
    monkeypatch.setattr(sac_module, "PROBE_HORIZON", 20)
    runs = []
    for every in (0, 25):
        lrn = SAC(spec(probe_every=every), 0)
        lrn.learn(100)
        runs.append((lrn.pop_episodes(), [p.detach().clone() for p in lrn.actor.parameters()],
                     lrn.pop_logs()["probes"]))
    (ep0, par0, pr0), (ep1, par1, pr1) = runs
    assert ep0 == ep1 and all(torch.equal(a, b) for a, b in zip(par0, par1))
    assert pr0 == [] and [p["env_step"] for p in pr1] == [50, 75, 100]   # from learning_starts = 40 on


def test_the_runner_writes_probes_csv_and_checks_it(tmp_path, monkeypatch):
    monkeypatch.setattr(sac_module, "PROBE_HORIZON", 20)
    s = spec(probe_every=30)
    r = run_seed(s, 0, profile="smoke", results=tmp_path, progress=False)
    assert r.status == "finished"
    rows = read_csv(tmp_path / "test-sac-probe" / "smoke" / "baseline" / "seed=0" / "probes.csv")
    assert [row["env_step"] for row in rows] == [60, 90, 120]
    info = read_json(tmp_path / "test-sac-probe" / "smoke" / "baseline" / "seed=0" / "run.json")
    assert "probes.csv" in info["checksums"]
    assert load_runs("test-sac-probe", "smoke", tmp_path)["baseline"][0]["probes"] == rows
    plain = run_seed(spec(probe_every=0), 0, profile="smoke", results=tmp_path / "plain", progress=False)
    assert not (tmp_path / "plain" / "test-sac-probe" / "smoke" / "baseline" / "seed=0" / "probes.csv").exists()
    assert plain.final_eval == r.final_eval


def test_probe_every_zero_keeps_the_hash_of_runs_made_before_it():
    """The committed SAC Humanoid runs predate ``algo.probe_every``: their recorded hash still holds."""
    from acbook.experiments.spec import load_spec
    from acbook.paths import results_dir, specs_dir

    humanoid = resolve(load_spec(specs_dir() / "sac-humanoid.yaml"), "short")
    assert humanoid.algo.probe_every == 0
    recorded = read_json(results_dir() / "sac-humanoid" / "short" / "baseline" / "seed=0" / "run.json")["spec_hash"]
    assert humanoid.content_hash() == recorded
    assert spec(probe_every=30).content_hash() != spec().content_hash()


@pytest.mark.slow    # a verify re-run: the fast tier keeps one verify canary
def test_verify_compares_probes_csv_too(tmp_path, monkeypatch):
    """`acbook verify` checks a learner's own logs as it checks updates.csv. The probe leaves the
    training run alone (above), so a rerun whose probe looks 5 steps further differs in probes.csv
    alone: before, verify called it identical."""
    from acbook.experiments.spec import load_spec
    from acbook.experiments.store.verify import verify_seed

    monkeypatch.setattr(sac_module, "PROBE_HORIZON", 20)
    d = yaml.safe_load(yaml.safe_dump(spec(total=420, probe_every=100).model_dump(mode="json")))   # 2 episodes
    d["profiles"], d["eval"]["every_steps"] = {"smoke": {}, "short": {}, "full": {}}, 210
    (tmp_path / "specs").mkdir()
    (tmp_path / "specs" / "test-sac-probe.yaml").write_text(yaml.safe_dump(d))
    spec_file = load_spec(tmp_path / "specs" / "test-sac-probe.yaml")
    results = tmp_path / "results"
    assert run_seed(resolve(spec_file, "smoke"), 0, profile="smoke", results=results, progress=False).status == "finished"

    v = verify_seed(spec_file, "smoke", "baseline", 0, results, tmp_path / "scratch1")
    assert v.same and v.identical and v.detail.endswith("; probes.csv identical"), v.detail
    monkeypatch.setattr(sac_module, "PROBE_HORIZON", 25)
    v = verify_seed(spec_file, "smoke", "baseline", 0, results, tmp_path / "scratch2")
    committed = results / "test-sac-probe" / "smoke" / "baseline" / "seed=0" / "probes.csv"
    assert not v.same and v.detail.startswith(f"{committed}: line 2 differs in column 'soft_return'"), v.detail
