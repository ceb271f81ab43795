"""train.warm_start (chapter 10's critic lag): a fresh actor under another run's critic and
normalization, taken from that run's final checkpoint, with the provenance in run.json."""

import numpy as np
import pytest
import torch
import yaml

from acbook.experiments.run import run_seed
from acbook.experiments.spec import SpecError, parse_spec, resolve
from acbook.experiments.store import read_json
from acbook.learners.ppo import PPO, advantage_stats

torch.set_num_threads(1)

SPEC = {
    "id": "warm-test", "seeds": [0],
    "env": {"id": "Pendulum-v1", "num_envs": 2, "normalize_obs": True, "normalize_reward": True,
            "max_episode_steps": 20},
    "algo": {"name": "ppo", "rollout_steps": 16, "epochs": 2, "minibatch_size": 8, "log_advantages": True},
    "network": {"hidden": [16, 16]},
    "train": {"total_steps": 64, "checkpoint_every": 1},
    "eval": {"every_steps": 64, "episodes": 1},
    "profiles": {"smoke": {}, "short": {"train.total_steps": 96}, "full": {}},
}
# the lag experiment: its own spec, warm from warm-test's short run
LAG = {**SPEC, "id": "warm-lag",
       "train": {**SPEC["train"], "warm_start": {"spec": "warm-test", "profile": "short",
                                                 "keep": ["critic", "normalization"]}},
       "variants": {"fresh_critic": {"train.warm_start.keep": ["normalization"]}}}


def spec_file(d=SPEC):
    return parse_spec(yaml.safe_dump(d))


def test_warm_start_copies_the_critic_and_the_statistics_and_nothing_else(tmp_path):
    source = run_seed(resolve(spec_file(), "short"), 0, profile="short", results=tmp_path, progress=False)
    warm = resolve(spec_file(LAG), "smoke")
    learner = PPO(warm, 0)
    fresh = PPO(warm, 0)
    from acbook.experiments.run import checkpoint
    from acbook.experiments.run import warm as warm_mod

    state = checkpoint.load(tmp_path / "warm-test" / "short" / "baseline" / "seed=0" / "ckpt")["learner"]
    learner.warm_start(state, ["critic", "normalization"])
    for k, v in learner.net.state_dict().items():
        want = state["net"][k] if k.startswith("critic.") else fresh.net.state_dict()[k]
        assert torch.equal(v, want), k                       # critic from the source, actor fresh
    from acbook.envs import find_wrapper, normalization
    from gymnasium.wrappers.vector import NormalizeObservation, NormalizeReward

    obs_rms, ret_rms = normalization(state["loop"]["env"])
    assert np.array_equal(find_wrapper(learner.loop.env, NormalizeObservation).obs_rms.mean, obs_rms.mean)
    assert find_wrapper(learner.loop.env, NormalizeReward).return_rms.count == ret_rms.count > 1
    assert warm_mod.source_dir(tmp_path / "warm-lag" / "smoke" / "baseline" / "seed=0", warm, 0) == \
        tmp_path / "warm-test" / "short" / "baseline" / "seed=0"
    assert source.status == "finished"
    learner.close(), fresh.close()


def test_a_warm_run_records_its_source_and_refuses_a_missing_one(tmp_path, capsys):
    warm = resolve(spec_file(LAG), "smoke", "fresh_critic")
    with pytest.raises(RuntimeError, match=r"train.warm_start: no run at .*warm-test/short/baseline/seed=0; "
                                           r"run `acbook run specs/warm-test.yaml --profile short"):
        run_seed(warm, 0, profile="smoke", variant="fresh_critic", results=tmp_path, progress=False)
    run_seed(resolve(spec_file(), "short"), 0, profile="short", results=tmp_path, progress=False)
    r = run_seed(warm, 0, profile="smoke", variant="fresh_critic", results=tmp_path, progress=False)
    d = tmp_path / "warm-lag" / "smoke" / "fresh_critic" / "seed=0"
    info = read_json(d / "run.json")
    assert r.status == "finished" and info["warm_start"]["run"] == "warm-test/short/baseline/seed=0"
    assert info["warm_start"]["env_steps"] == 96 and info["warm_start"]["keep"] == ["normalization"]
    rows = (d / "updates.csv").read_text().splitlines()
    assert "adv_neg_frac" in rows[0] and "target_mean" in rows[0]      # log_advantages


def test_bad_warm_starts_are_refused_naming_the_key():
    self_ref = {**LAG, "train": {**LAG["train"], "warm_start": {"spec": "warm-lag", "profile": "smoke"}}}
    with pytest.raises(SpecError, match="train.warm_start: a run cannot start from itself"):
        resolve(spec_file(self_ref), "smoke")
    with pytest.raises(SpecError, match=r"variants.x.train.warm_start.keep.0"):
        resolve(spec_file({**LAG, "variants": {"x": {"train.warm_start.keep": ["actor"]}}}), "smoke", "x")


def test_advantage_stats_count_the_raw_advantages_of_the_valid_steps():
    class F:  # a flattened batch: two valid steps of three
        adv = torch.tensor([-2.0, 1.0, 5.0])
        mask = torch.tensor([True, True, False])
        values_old = torch.tensor([1.0, 3.0, 100.0])
        returns = torch.tensor([0.0, 4.0, -100.0])
    s = advantage_stats(F)
    assert s["adv_mean"] == -0.5 and s["adv_neg_frac"] == 0.5 and s["value_mean"] == 2.0 and s["target_mean"] == 2.0
    assert s["adv_std"] == pytest.approx(np.std([-2.0, 1.0], ddof=1))


def test_verify_reruns_a_warm_started_seed_from_the_same_source(tmp_path):
    from acbook.experiments.store.verify import verify

    run_seed(resolve(spec_file(), "short"), 0, profile="short", results=tmp_path, progress=False)
    lag = spec_file(LAG)
    run_seed(resolve(lag, "smoke"), 0, profile="smoke", results=tmp_path, progress=False)
    [v] = verify(lag, "smoke", tmp_path)
    assert v.same, v.detail
    import shutil
    shutil.rmtree(tmp_path / "warm-test" / "short" / "baseline" / "seed=0" / "ckpt")
    [v] = verify(lag, "smoke", tmp_path)
    assert not v.same and "whose final checkpoint is not on disk" in v.detail
