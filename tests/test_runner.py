"""Runner and artifacts with a deterministic fake learner (tests/fake_learner.py)."""

import os
import subprocess
from pathlib import Path

import pytest
import torch
import yaml

from acbook.experiments import run as runner
from acbook.experiments.run import RunConflict, run_seed
from acbook.experiments.spec import load_spec, parse_spec, resolve
from acbook.experiments.store import CsvLog, atomic_write_text, read_csv, read_json
from acbook.experiments.store.staleness import stale_results

import fake_learner
from conftest import FAKE
from killing import run_and_kill

TESTS = Path(__file__).parent

SPEC = {
    "id": "fake-test",
    "env": {"id": "CartPole-v1", "num_envs": 2},
    "algo": {"name": "actor_critic", "rollout_steps": 5},
    "train": {"total_steps": 600, "checkpoint_every": 7, "log_every": 3},
    "eval": {"every_steps": 200, "episodes": 3},
    "seeds": [0, 1],
    "profiles": {"smoke": {"train.total_steps": 300}, "short": {}, "full": {"train.total_steps": 3000}},
    "variants": {"fast": {"algo.actor_lr": 0.01}},
}


def write_spec(dirpath: Path, spec: dict = SPEC) -> Path:
    path = dirpath / "specs" / f"{spec['id']}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


@pytest.fixture
def fake(register_fake):
    return register_fake


def smoke(spec: dict = SPEC, profile="smoke", variant="baseline"):
    return resolve(parse_spec(yaml.safe_dump(spec)), profile, variant)


def csvs(run_dir: Path) -> dict:
    out = {k: read_csv(run_dir / f"{k}.csv") for k in ("episodes", "evals", "updates")}
    for row in out["updates"]:
        row.pop("steps_per_s")      # wall-clock: the one column that may differ
    return out


# ----------------------------------------------------------------------------------------
# artifacts

def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path):
    path = tmp_path / "a.txt"
    atomic_write_text(path, "old")

    class Boom(Exception):
        pass

    def bad(f):
        f.write("half")
        raise Boom

    from acbook.experiments.store import atomic_write

    with pytest.raises(Boom):
        atomic_write(path, bad, mode="w")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]   # no temp file left behind


def test_csv_log_append_widen_truncate(tmp_path):
    log = CsvLog(tmp_path / "u.csv")
    log.append([{"update": 1, "loss": 0.5}, {"update": 2, "loss": 0.25}])
    log.append([{"update": 3, "loss": 0.125, "kl": 0.1}])   # a new column widens the header
    assert read_csv(log.path) == [{"update": 1, "loss": 0.5, "kl": None}, {"update": 2, "loss": 0.25, "kl": None},
                                  {"update": 3, "loss": 0.125, "kl": 0.1}]
    with open(log.path, "a") as f:                           # a crash mid-row
        f.write("4,0.06")
    again = CsvLog(log.path)
    assert len(again) == 3
    again.truncate(2)
    assert [r["update"] for r in read_csv(log.path)] == [1, 2]
    again.append([{"update": 3, "loss": 1 / 3, "kl": 0.2}])
    assert read_csv(log.path)[-1] == {"update": 3, "loss": 1 / 3, "kl": 0.2}   # floats round-trip exactly


def test_eval_returns_round_trip(tmp_path):
    log = CsvLog(tmp_path / "e.csv")
    log.append([{"env_step": 0, "returns": [1.5, -2.0, 1 / 7]}, {"env_step": 5, "returns": [3.0]}])
    rows = read_csv(log.path)
    assert rows[0]["returns"] == [1.5, -2.0, 1 / 7] and rows[1]["returns"] == [3.0]


# ----------------------------------------------------------------------------------------
# runs

def test_run_writes_the_artifacts(tmp_path, fake):
    spec = smoke()
    r = run_seed(spec, 0, profile="smoke", results=tmp_path)
    d = tmp_path / "fake-test" / "smoke" / "baseline" / "seed=0"
    assert r.status == "finished" and Path(r.run_dir) == d
    assert r.env_steps == 300 and r.updates == 30            # 300 steps / (2 envs x 5 steps)
    info = read_json(d / "run.json")
    assert info["status"] == "finished" and info["error"] is None
    assert info["spec_hash"] == spec.content_hash()
    assert info["provenance"]["packages"]["torch"] == torch.__version__
    assert set(info["provenance"]) >= {"acbook_version", "git", "packages", "python", "machine"}
    assert "started" in info and "ended" in info
    assert yaml.safe_load((d / "spec.yaml").read_text()) == spec.model_dump(mode="json")
    logs = csvs(d)
    assert [r["update"] for r in logs["updates"]] == list(range(3, 31, 3))
    assert list(logs["updates"][0]) == ["update", "env_step", "actor_loss", "critic_loss", "entropy"]
    assert [r["env_step"] for r in logs["evals"]] == [0, 200, 300]    # start, every 200 steps, end
    assert all(len(r["returns"]) == 3 for r in logs["evals"])
    assert logs["episodes"] and list(logs["episodes"][0]) == ["env_step", "return", "length"]
    assert (d / "ckpt" / "last.pt").exists()
    assert fake.closed >= 1


def test_finished_seed_is_skipped(tmp_path, fake, monkeypatch):
    spec = smoke()
    run_seed(spec, 0, profile="smoke", results=tmp_path)

    def no(*a, **k):
        raise AssertionError("a finished seed must not build a learner")

    monkeypatch.setattr(fake, "__init__", no)
    assert run_seed(spec, 0, profile="smoke", results=tmp_path).status == "skipped"


def test_different_spec_is_refused_and_force_moves_it_aside(tmp_path, fake):
    run_seed(smoke(), 0, profile="smoke", results=tmp_path)
    d = tmp_path / "fake-test" / "smoke" / "baseline" / "seed=0"
    before = (d / "episodes.csv").read_text()
    changed = dict(SPEC, algo={"name": "actor_critic", "rollout_steps": 5, "gamma": 0.9})
    with pytest.raises(RunConflict, match=r"seed=0 holds results of a different spec \(hash [0-9a-f]{8} != "
                                          r"[0-9a-f]{8}\); move it away or use --force"):
        run_seed(smoke(changed), 0, profile="smoke", results=tmp_path)
    assert (d / "episodes.csv").read_text() == before
    r = run_seed(smoke(changed), 0, profile="smoke", results=tmp_path, force=True)
    assert r.status == "finished"
    old = [p for p in d.parent.iterdir() if p.name.startswith("seed=0.old-")]
    assert len(old) == 1 and (old[0] / "episodes.csv").read_text() == before   # kept, not deleted


def test_nan_stops_the_run_and_keeps_the_last_good_checkpoint(tmp_path, fake, monkeypatch):
    monkeypatch.setattr(fake, "nan_at", 17)
    r = run_seed(smoke(), 0, profile="smoke", results=tmp_path)
    assert r.status == "failed" and r.error == "update 17: critic loss is nan"
    d = Path(r.run_dir)
    info = read_json(d / "run.json")
    assert info["status"] == "failed" and info["error"] == "update 17: critic loss is nan"
    ckpt = torch.load(d / "ckpt" / "last.pt", weights_only=False)
    assert ckpt["updates"] == 14                  # checkpoint_every 7: the last good one
    assert read_csv(d / "updates.csv")[-1]["update"] == 15


def test_resume_from_checkpoint_in_process_equals_uninterrupted(tmp_path, fake, monkeypatch):
    spec = smoke()
    run_seed(spec, 0, profile="smoke", results=tmp_path / "a")
    monkeypatch.setattr(fake, "nan_at", 25)      # stop the run part-way (checkpoint at 21) ...
    run_seed(spec, 0, profile="smoke", results=tmp_path / "b")
    monkeypatch.setattr(fake, "nan_at", None)    # ... then rerun: it resumes from update 21
    r = run_seed(spec, 0, profile="smoke", results=tmp_path / "b")
    assert r.status == "finished" and r.resumed_from == 21
    rel = Path("fake-test/smoke/baseline/seed=0")
    assert csvs(tmp_path / "b" / rel) == csvs(tmp_path / "a" / rel)
    assert read_json(tmp_path / "b" / rel / "run.json")["resumed"][0]["update"] == 21


@pytest.mark.slow   # make test's SIGKILL resume: test_runner_specs, the real learner killed the same way
def test_resume_after_sigkill_equals_uninterrupted(tmp_path):
    """A real process killed with SIGKILL mid-run, then resumed, matches an uninterrupted run."""
    spec_dict = dict(SPEC, train={"total_steps": 1200, "checkpoint_every": 7, "log_every": 3})
    spec_path = write_spec(tmp_path, spec_dict)
    d = tmp_path / "killed" / "fake-test" / "short" / "baseline" / "seed=0"

    def ready():  # a checkpoint and rows written after it
        return ((d / "ckpt" / "last.pt").exists() and (d / "updates.csv").exists()
                and len(read_csv(d / "updates.csv")) >= 10)

    run_and_kill([spec_path, "--profile", "short", "--seed", "0", "--results", tmp_path / "killed",
                  "--learner", FAKE, "--no-progress"], ready, sleep="0.02", poll=0.05)
    ckpt = torch.load(d / "ckpt" / "last.pt", weights_only=False)
    assert ckpt["rows"]["updates"] < len(read_csv(d / "updates.csv"))   # rows past the checkpoint exist
    assert read_json(d / "run.json")["status"] == "running"

    spec = resolve(load_spec(spec_path), "short")
    r = run_seed(spec, 0, profile="short", results=tmp_path / "killed", learner=FAKE)  # the same learner
    assert r.status == "finished" and r.resumed_from == ckpt["updates"]
    run_seed(spec, 0, profile="short", results=tmp_path / "clean", learner=FAKE)
    clean = tmp_path / "clean" / "fake-test" / "short" / "baseline" / "seed=0"
    assert csvs(d) == csvs(clean)
    assert read_json(d / "run.json")["final_eval"] == read_json(clean / "run.json")["final_eval"]


def test_a_second_process_on_the_same_run_dir_is_refused(tmp_path, fake):
    spec = smoke()
    d = runner.run_dir_for(spec, "smoke", "baseline", 0, tmp_path)
    for lock in (runner.lock_path(d), d / "ckpt" / "lock"):   # beside the folder; in it (an older acbook's)
        with runner._Lock(lock, d):
            with pytest.raises(runner.RunBusy, match=f"is busy: process {os.getpid()} is running it"):
                run_seed(spec, 0, profile="smoke", results=tmp_path)


def test_learner_lookup():
    assert runner.learner_class(FAKE) is fake_learner.FakeLearner
    with pytest.raises(KeyError, match="no learner registered for algo 'trpo'"):
        runner.learner_class("trpo")


# ----------------------------------------------------------------------------------------
# stale results

def test_stale_results_lists_dirs_whose_spec_changed(tmp_path, fake):
    spec_path = write_spec(tmp_path)
    for variant in ("baseline", "fast"):
        run_seed(resolve(load_spec(spec_path), "smoke", variant), 0, profile="smoke", variant=variant,
                 results=tmp_path / "results")
    assert stale_results(tmp_path, tracked_only=False) == []
    changed = dict(SPEC, variants={"fast": {"algo.actor_lr": 0.02}})
    write_spec(tmp_path, changed)
    stale = stale_results(tmp_path, tracked_only=False)
    assert [s[0] for s in stale] == ["results/fake-test/smoke/fast/seed=0"]
    assert "spec hash" in stale[0][1] and "!= current" in stale[0][1]
    write_spec(tmp_path, dict(SPEC, variants={}))
    assert "unknown variant 'fast'" in stale_results(tmp_path, tracked_only=False)[0][1]
    (tmp_path / "specs" / "fake-test.yaml").unlink()
    assert all("no spec with id 'fake-test'" in s[1] for s in stale_results(tmp_path, tracked_only=False))


# ----------------------------------------------------------------------------------------
# sweeps

def test_sweep_in_process_runs_every_variant_and_seed(tmp_path, fake):
    from acbook.experiments.sweep import sweep

    sf = parse_spec(yaml.safe_dump(SPEC))
    out = sweep(sf, "smoke", jobs=1, results=tmp_path)
    assert [(Path(r.run_dir).parent.name, Path(r.run_dir).name, r.status) for r in out] == [
        ("baseline", "seed=0", "finished"), ("baseline", "seed=1", "finished"),
        ("fast", "seed=0", "finished"), ("fast", "seed=1", "finished")]
    assert [r.status for r in sweep(sf, "smoke", jobs=1, results=tmp_path)] == ["skipped"] * 4


def test_sweep_refuses_before_running_anything(tmp_path, fake):
    from acbook.experiments.sweep import sweep

    sf = parse_spec(yaml.safe_dump(SPEC))
    run_seed(resolve(sf, "smoke", "fast"), 1, profile="smoke", variant="fast", results=tmp_path)
    changed = parse_spec(yaml.safe_dump(dict(SPEC, variants={"fast": {"algo.actor_lr": 0.5}})))
    with pytest.raises(RunConflict, match="fast/seed=1 holds results of a different spec"):
        sweep(changed, "smoke", jobs=1, results=tmp_path)
    assert not (tmp_path / "fake-test" / "smoke" / "baseline").exists()


def test_sweep_process_pool(tmp_path, fake):
    from acbook.experiments.sweep import sweep

    sf = parse_spec(yaml.safe_dump(SPEC))
    out = sweep(sf, "smoke", jobs=2, results=tmp_path, variants=["baseline"], learner=FAKE)
    assert [r.status for r in out] == ["finished", "finished"]
    clean = run_seed(resolve(sf, "smoke"), 1, profile="smoke", results=tmp_path / "inproc")
    assert csvs(Path(out[1].run_dir)) == csvs(Path(clean.run_dir))   # same numbers in a worker


@pytest.mark.slow   # starts a local Ray instance (seconds of start-up alone)
@pytest.mark.skipif(__import__("importlib").util.find_spec("ray") is None,
                    reason="ray is not installed (pip install 'acbook[ray]')")
def test_sweep_on_a_local_ray_instance(tmp_path):
    from acbook.experiments.sweep import sweep

    sf = parse_spec(yaml.safe_dump(SPEC))
    out = sweep(sf, "smoke", jobs=2, backend="ray", results=tmp_path, variants=["baseline"], learner=FAKE,
                ray_init={"num_cpus": 2, "include_dashboard": False, "configure_logging": False})
    assert [r.status for r in out] == ["finished", "finished"]
    assert [read_json(Path(r.run_dir) / "run.json")["status"] for r in out] == ["finished", "finished"]


def test_stale_results_in_git_only_checks_committed_dirs(tmp_path, fake):
    spec_path = write_spec(tmp_path)
    for variant in ("baseline", "fast"):
        run_seed(resolve(load_spec(spec_path), "smoke", variant), 0, profile="smoke", variant=variant,
                 results=tmp_path / "results")
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "specs", "results/fake-test/smoke/fast/seed=0/run.json"], check=True)
    subprocess.run([*git, "commit", "-qm", "x"], check=True)
    write_spec(tmp_path, dict(SPEC, algo={"name": "actor_critic", "rollout_steps": 5, "gamma": 0.5}))
    assert [s[0] for s in stale_results(tmp_path)] == ["results/fake-test/smoke/fast/seed=0"]
    assert len(stale_results(tmp_path, tracked_only=False)) == 2


def test_run_spec_runs_the_profile_seeds(tmp_path, fake):
    out = runner.run_spec(write_spec(tmp_path), "smoke", "fast", results=tmp_path / "results")
    assert [(Path(r.run_dir).name, r.status) for r in out] == [("seed=0", "finished"), ("seed=1", "finished")]


def test_run_puts_torch_threads_back(tmp_path, fake):
    before = torch.get_num_threads()
    run_seed(smoke(), 0, profile="smoke", results=tmp_path)
    assert torch.get_num_threads() == before
