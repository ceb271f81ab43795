"""Damaged, stale and unwritable results: refused, naming the file, without a traceback.

The CLI runs in real subprocesses (tests/killing.py) with the fake learner (tests/fake_learner.py)."""

import os
import stat
import subprocess
from pathlib import Path

import pytest

from acbook.cli import main
from acbook.experiments import stats as aggregate
from acbook.experiments.run import run_seed
from acbook.experiments.spec import load_spec, resolve
from acbook.experiments.store import DamagedFile, ResultsWriteError, atomic_write, git_state, read_json

from conftest import FAKE
from inproc import run_cli
from killing import start
from test_runner import SPEC, smoke, write_spec


def cli(*args, **env):
    """``acbook ARGS`` through the CLI's entry point in this process: (exit status, stdout, stderr)."""
    p = run_cli(*args, cwd=Path.cwd(), env=env)
    return p.returncode, p.stdout, p.stderr


def finished(tmp_path, seeds=(0,)):
    """Finished seeds of the fake spec, made in this process with --learner's identity."""
    spec_path = write_spec(tmp_path)
    results = tmp_path / "results"
    for seed in seeds:
        assert run_seed(smoke(), seed, profile="smoke", results=results, learner=FAKE).status == "finished"
    return spec_path, results, results / "fake-test" / "smoke" / "baseline"


@pytest.mark.parametrize("damage", ["truncate evals.csv", "garble a row of evals.csv", "edit spec.yaml"])
def test_a_damaged_finished_seed_is_refused_and_force_reruns_it(tmp_path, damage):
    spec_path, results, base = finished(tmp_path)
    d = base / "seed=0"
    info = read_json(d / "run.json")
    assert set(info["checksums"]) == {"spec.yaml", "episodes.csv", "evals.csv", "updates.csv"}
    name = "spec.yaml" if "spec" in damage else "evals.csv"
    text = (d / name).read_text()
    if damage.startswith("truncate"):
        (d / name).write_text(text[: len(text) // 2])
    elif damage.startswith("garble"):
        lines = text.splitlines(keepends=True)
        (d / name).write_text("".join([*lines[:2], lines[2].replace(",", ",9", 1), *lines[3:]]))
    else:
        (d / name).write_text(text.replace("gamma: 0.99", "gamma: 0.5"))

    args = ("run", spec_path, "--seed", "0", "--results", results, "--learner", FAKE, "--no-progress")
    rc, out, err = cli(*args)
    assert rc == 1 and "Traceback" not in err
    assert err.strip() == (f"acbook: {d / name} changed after the seed finished (sha256 differs from run.json); "
                           "rerun that seed with --force, which moves the old directory aside")
    with pytest.raises(DamagedFile, match=f"{d / name} changed after the seed finished"):
        aggregate.load_runs("fake-test", "smoke", results)

    assert main(list(map(str, args)) + ["--force"]) == 0
    moved = [p for p in base.iterdir() if p.name.startswith("seed=0.old-")]
    assert len(moved) == 1 and (moved[0] / name).read_text() != text     # kept aside, never deleted
    assert aggregate.load_runs("fake-test", "smoke", results)["baseline"][0]["run"]["status"] == "finished"


@pytest.mark.parametrize("what", ["ckpt/last.pt", "run.json"])
def test_a_truncated_checkpoint_or_run_json_is_named(tmp_path, what):
    spec_path = write_spec(tmp_path)
    rc, _, err = cli("run", spec_path, "--seed", "0", "--results", tmp_path / "results", "--no-progress",
                     "--learner", FAKE, ACBOOK_FAKE_NAN_AT="20")   # fails at update 20, checkpoints kept
    assert rc == 1 and "critic loss is nan" in err
    f = tmp_path / "results" / "fake-test" / "smoke" / "baseline" / "seed=0" / what
    f.write_bytes(f.read_bytes()[:40])
    rc, out, err = cli("run", spec_path, "--seed", "0", "--results", tmp_path / "results", "--no-progress",
                       "--learner", FAKE)
    assert rc == 1 and "Traceback" not in err, err
    kind = "a damaged checkpoint" if what.endswith(".pt") else "damaged"
    assert err.startswith(f"acbook: {f} is {kind} (") and err.rstrip().endswith(
        "rerun that seed with --force, which moves the old directory aside"), err


def test_one_bad_run_json_fails_only_its_seed_in_a_sweep(tmp_path):
    spec_path, results, base = finished(tmp_path, seeds=(0,))
    (base / "seed=0" / "run.json").write_text('{"spec_hash": "ab')
    rc, out, err = cli("sweep", spec_path, "--variant", "baseline", "--jobs", "1", "--results", results,
                       "--learner", FAKE)
    assert rc == 1 and "Traceback" not in err
    assert "2 runs: 1 failed, 1 finished" in out
    assert f"{base / 'seed=0' / 'run.json'} is damaged (JSONDecodeError" in err
    assert f"to rerun: {base / 'seed=0'}" in err


@pytest.mark.parametrize("where", ["results is a file", "a parent is a file"])
def test_a_results_path_that_is_not_a_folder_is_named(tmp_path, where):
    spec_path = write_spec(tmp_path)
    results = tmp_path / "results"
    if where == "results is a file":
        results.write_text("not a folder")
    else:
        results.mkdir()
        (results / "fake-test").write_text("not a folder")
    rc, out, err = cli("run", spec_path, "--seed", "0", "--results", results, "--learner", FAKE, "--no-progress")
    assert rc == 1 and "Traceback" not in err
    assert err.startswith(f"acbook: cannot write {results}/fake-test/smoke/baseline/ckpt/seed=0.lock: "
                          "a part of the results path is a file, not a folder"), err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes through read-only permissions")
def test_a_read_only_results_folder_is_named(tmp_path):
    spec_path = write_spec(tmp_path)
    results = tmp_path / "results"
    results.mkdir()
    results.chmod(0o555)
    rc, out, err = cli("run", spec_path, "--seed", "0", "--results", results, "--learner", FAKE, "--no-progress")
    assert rc == 1 and "Traceback" not in err and "is not writable" in err


def test_a_full_disk_is_reported_as_one(tmp_path, monkeypatch):
    """torch.save on a full disk raises RuntimeError('... unexpected pos ...'); the message says why."""
    import shutil

    def save(obj, f):
        raise RuntimeError("[enforce fail at inline_container.cc:664] . unexpected pos 64 vs 0")

    monkeypatch.setattr(shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10**9, 10**9, 0))
    with pytest.raises(ResultsWriteError, match=rf"cannot write {tmp_path}/last.pt: the disk is full"):
        atomic_write(tmp_path / "last.pt", lambda f: save({}, f))
    assert list(tmp_path.iterdir()) == []


def test_half_written_temp_files_are_cleaned_and_files_are_0644(tmp_path, register_fake):
    old = os.umask(0o022)
    try:
        d = tmp_path / "fake-test" / "smoke" / "baseline" / "seed=0"
        (d / "ckpt").mkdir(parents=True)
        for p in (d / ".run.json.x1y2.tmp", d / ".episodes.csv.abc.tmp", d / "ckpt" / ".last.pt.q.tmp"):
            p.write_text("half")
        run_seed(smoke(), 0, profile="smoke", results=tmp_path)
    finally:
        os.umask(old)
    assert not list(d.rglob("*.tmp"))
    for name in ("run.json", "spec.yaml", "episodes.csv", "evals.csv", "updates.csv", "ckpt/last.pt"):
        assert stat.S_IMODE((d / name).stat().st_mode) == 0o644, name
    ignored = subprocess.run(["git", "check-ignore", "-q", "results/x/short/baseline/seed=0/.run.json.ab.tmp"],
                             cwd=Path(__file__).parent.parent)
    assert ignored.returncode == 0


def test_the_learner_is_part_of_a_runs_identity(tmp_path):
    """A run made with --learner is not skipped as the registered learner's, and vice versa."""
    spec_path, results, base = finished(tmp_path)
    info = read_json(base / "seed=0" / "run.json")
    assert info["learner"] == FAKE and info["learner_class"] == FAKE
    rc, out, err = cli("run", spec_path, "--seed", "0", "--results", results, "--no-progress")
    assert rc == 1 and "Traceback" not in err
    assert (f"{base / 'seed=0'} holds results of learner 'fake_learner:FakeLearner', this run uses "
            "'actor_critic'") in err


def test_the_registered_learner_is_recorded_by_its_algo_name(tmp_path, register_fake):
    r = run_seed(smoke(), 0, profile="smoke", results=tmp_path)
    info = read_json(Path(r.run_dir) / "run.json")
    assert info["learner"] == "actor_critic" and info["format"] == 2     # survives a module move
    assert info["learner_class"] == FAKE                                # what ran, for the record


@pytest.mark.parametrize("env,why", [
    ({"id": "Humanoid-v5", "num_envs": 2, "backend": "envpool"},
     r"is an EnvPool run, which cannot resume exactly \(EnvPool's env states cannot be saved\); "
     r"resume it from fresh episodes with `acbook run --approximate-resume`"),
], ids=["envpool"])
def test_inexact_resume_is_refused_with_the_way_out(tmp_path, register_fake, env, why):
    spec_dict = dict(SPEC, env=env)
    register_fake.nan_at = 20
    r = run_seed(smoke(spec_dict), 0, profile="smoke", results=tmp_path)
    assert r.status == "failed" and (Path(r.run_dir) / "ckpt" / "last.pt").exists()
    register_fake.nan_at = None
    from acbook.experiments.run import RunConflict

    with pytest.raises(RunConflict, match=why):
        run_seed(smoke(spec_dict), 0, profile="smoke", results=tmp_path)
    r = run_seed(smoke(spec_dict), 0, profile="smoke", results=tmp_path, force=True)
    assert r.status == "finished" and r.resumed_from is None            # started over, from scratch


def test_dirty_counts_untracked_files_under_the_package_and_specs(tmp_path):
    git = ["git", "-C", str(tmp_path), "-c", "user.email=t@t", "-c", "user.name=t"]
    for p in ("acbook/a.py", "specs/s.yaml", "results/r.csv"):
        (tmp_path / p).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / p).write_text("x")
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-qm", "x"], check=True)
    assert git_state(tmp_path)["dirty"] is False
    (tmp_path / "results" / "r.csv").write_text("rows being written")   # results never make it dirty
    (tmp_path / "results" / "new.csv").write_text("y")
    assert git_state(tmp_path)["dirty"] is False
    (tmp_path / "acbook" / "new_module.py").write_text("y")             # untracked code does
    state = git_state(tmp_path)
    assert state["dirty"] is True and state["changed"] == ["acbook/new_module.py"]
    (tmp_path / "acbook" / "a.py").write_text("edited")                 # a tracked edit, named in full
    assert git_state(tmp_path)["changed"] == ["acbook/a.py", "acbook/new_module.py"]


def test_provenance_keeps_the_code_state_this_process_loaded(monkeypatch):
    from acbook.experiments import store as artifacts

    calls = []
    monkeypatch.setattr(artifacts, "git_state", lambda repo: calls.append(repo) or {"commit": f"c{len(calls)}"})
    artifacts._loaded_code_state.cache_clear()
    try:
        first, second = artifacts.provenance()["git"], artifacts.provenance()["git"]
        assert first == second == {"commit": "c1"} and len(calls) == 1   # a later commit on disk is not read
    finally:
        artifacts._loaded_code_state.cache_clear()


def test_provenance_records_the_device_the_run_used(tmp_path):
    spec = resolve(load_spec("specs/breakit-cartpole.yaml"), "smoke")
    r = run_seed(spec, 0, profile="smoke", results=tmp_path, progress=False)
    machine = read_json(Path(r.run_dir) / "run.json")["provenance"]["machine"]
    assert machine["device"] == {"type": "cpu"}


def test_device_info_names_a_gpu():
    import torch

    from acbook.experiments.store import device_info

    assert device_info("cpu") == {"type": "cpu"}
    if torch.cuda.is_available():
        assert device_info("cuda")["name"] == torch.cuda.get_device_name(0)
