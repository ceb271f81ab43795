"""Every spec in specs/ validates and runs its smoke profile; the real learner resumes exactly."""

import importlib.util
from pathlib import Path

import pytest
import yaml

from acbook.experiments.run import run_seed
from acbook.experiments.spec import load_spec, resolve, resolve_all
from acbook.experiments.store import read_csv, read_json
from killing import run_and_kill

ROOT = Path(__file__).parent.parent
SPECS = sorted((ROOT / "specs").glob("*.yaml"))
has_learner = importlib.util.find_spec("acbook.learners.a2c") is not None
needs_learner = pytest.mark.skipif(not has_learner, reason="no learner registered for actor_critic")


def csvs(run_dir: Path) -> dict:
    out = {k: read_csv(run_dir / f"{k}.csv") for k in ("episodes", "evals", "updates")}
    for row in out["updates"]:
        row.pop("steps_per_s")
    return out


@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_spec_validates_in_every_combination(path):
    assert resolve_all(load_spec(path))


@needs_learner
@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_spec_smoke_profile_runs(path, tmp_path):
    """Each variant's first smoke seed. The baseline must finish; a variant may end in a
    FloatingPointError (a Break-It variant can diverge), recorded as status failed."""
    sf = load_spec(path)
    for variant in sf.variant_names():
        spec = resolve(sf, "smoke", variant)
        ws = spec.train.warm_start
        if ws is not None:   # its source run first, in the same results root
            src = resolve(load_spec(ROOT / "specs" / f"{ws.spec}.yaml"), ws.profile, ws.variant)
            run_seed(src, spec.seeds[0], profile=ws.profile, variant=ws.variant, results=tmp_path, progress=False)
        r = run_seed(spec, spec.seeds[0], profile="smoke", variant=variant, results=tmp_path, progress=False)
        d = Path(r.run_dir)
        assert read_json(d / "run.json")["status"] == r.status
        if variant == "baseline" or r.status != "failed":
            assert r.status == "finished", r.error
            assert r.env_steps >= spec.train.total_steps
            assert read_csv(d / "evals.csv") and read_csv(d / "updates.csv")
        else:
            assert r.error.startswith("update "), r.error


SPEC = {
    "id": "cartpole-resume",
    "env": {"id": "CartPole-v1", "num_envs": 4},
    "algo": {"name": "actor_critic", "rollout_steps": 5, "advantage": "gae", "entropy_coef": 0.01},
    "network": {"hidden": [16]},
    "train": {"total_steps": 3000, "checkpoint_every": 10, "log_every": 5},
    "eval": {"every_steps": 1000, "episodes": 2},
    "seeds": [3],
    "profiles": {"smoke": {}, "short": {}, "full": {}},
}


@needs_learner
def test_real_learner_resumes_after_sigkill_to_the_same_numbers(tmp_path):
    spec_path = tmp_path / "spec.yaml"
    spec_path.write_text(yaml.safe_dump(SPEC))
    d = tmp_path / "killed" / "cartpole-resume" / "smoke" / "baseline" / "seed=3"

    def ready():  # a checkpoint (update 10, 20, ...) and rows past it
        if not ((d / "ckpt" / "last.pt").exists() and (d / "updates.csv").exists()):
            return False
        rows = read_csv(d / "updates.csv")
        return bool(rows) and rows[-1]["update"] % 10 == 5 and rows[-1]["update"] > 20

    run_and_kill([spec_path, "--results", tmp_path / "killed", "--learner", "slow_learner:SlowActorCritic",
                  "--no-progress"], ready, sleep="0.01", poll=0.01)

    import torch

    ckpt = torch.load(d / "ckpt" / "last.pt", weights_only=False)
    assert ckpt["rows"]["updates"] < len(read_csv(d / "updates.csv"))
    spec = resolve(load_spec(spec_path), "smoke")
    r = run_seed(spec, 3, profile="smoke", results=tmp_path / "killed", progress=False,
                 learner="slow_learner:SlowActorCritic")   # the learner is part of the run's identity
    assert r.status == "finished" and r.resumed_from == ckpt["updates"]
    clean = run_seed(spec, 3, profile="smoke", results=tmp_path / "clean", progress=False)
    assert csvs(d) == csvs(Path(clean.run_dir))
    assert r.final_eval == clean.final_eval
