"""SIGINT and SIGTERM to `acbook run` and `acbook sweep`, and a sweep worker killed by the OS:
real processes, real signals, the fake learner (tests/fake_learner.py) slowed per update."""

import os
import signal
from pathlib import Path

import pytest

from acbook.experiments.run import run_seed
from acbook.experiments.spec import load_spec, resolve
from acbook.experiments.store import read_csv, read_json

from conftest import FAKE
from killing import group_pids, holders, start, wait_group_gone, wait_until
from test_runner import SPEC, csvs, write_spec

LONG = dict(SPEC, train={"total_steps": 1200, "checkpoint_every": 7, "log_every": 3}, seeds=list(range(6)))


def seed_dir(results: Path, seed: int, variant: str = "baseline") -> Path:
    return results / "fake-test" / "short" / variant / f"seed={seed}"


def status(d: Path) -> str | None:
    return read_json(d / "run.json")["status"] if (d / "run.json").exists() else None


def has_rows(d: Path, n: int = 3) -> bool:
    return (d / "updates.csv").exists() and len(read_csv(d / "updates.csv")) >= n


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_run_stops_on_a_signal_with_a_checkpoint_and_resumes_exactly(tmp_path, sig, code):
    spec_path = write_spec(tmp_path, LONG)
    results = tmp_path / "results"
    d0 = seed_dir(results, 0)
    proc = start("run", [spec_path, "--profile", "short", "--seed", "0", "1", "--results", results,
                         "--learner", FAKE, "--no-progress"], sleep="0.02")
    wait_until(proc, lambda: has_rows(d0, 5))
    os.killpg(proc.pid, sig)                      # Ctrl-C reaches the whole process group
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "Traceback" not in err
    summary = [line for line in err.splitlines() if line.startswith("stopped by")]
    assert summary == [f"stopped by {sig.name}: 2 runs: 1 interrupted, 1 not started; the same command "
                       "resumes the interrupted and runs the rest (1 to rerun)"], err
    info = read_json(d0 / "run.json")
    assert info["status"] == "interrupted" and info["interrupted"]["signal"] == sig.name
    assert not seed_dir(results, 1).exists()      # nothing new started after the signal
    assert not group_pids(proc.pid)

    spec = resolve(load_spec(spec_path), "short")
    r = run_seed(spec, 0, profile="short", results=results, learner=FAKE)
    assert r.status == "finished" and r.resumed_from == info["interrupted"]["checkpoint_update"]
    clean = run_seed(spec, 0, profile="short", results=tmp_path / "clean", learner=FAKE)
    assert csvs(d0) == csvs(Path(clean.run_dir))


@pytest.mark.parametrize("to_group", [False, True], ids=["SIGTERM-to-driver", "SIGINT-to-group"])
def test_sweep_stops_on_a_signal_and_leaves_no_process_behind(tmp_path, to_group):
    spec_path = write_spec(tmp_path, LONG)
    results = tmp_path / "results"
    proc = start("sweep", [spec_path, "--profile", "short", "--variant", "baseline", "--jobs", "2",
                           "--results", results, "--learner", FAKE], sleep="0.02")
    wait_until(proc, lambda: has_rows(seed_dir(results, 0)) and has_rows(seed_dir(results, 1)))
    if to_group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        os.kill(proc.pid, signal.SIGTERM)
    out, err = proc.communicate(timeout=90)
    sig = signal.SIGINT if to_group else signal.SIGTERM
    assert proc.returncode == 128 + sig, err
    assert "Traceback" not in err
    assert f"stopped by {sig.name}: 6 runs: 2 interrupted, 4 not started" in err
    assert [status(seed_dir(results, s)) for s in range(6)] == ["interrupted"] * 2 + [None] * 4
    assert wait_group_gone(proc.pid) == []        # no worker, no forkserver left
    for s in (0, 1):                              # each in-flight seed checkpointed where it stopped
        assert (seed_dir(results, s) / "ckpt" / "last.pt").exists()


def test_a_dead_worker_fails_only_its_own_seed(tmp_path):
    spec_path = write_spec(tmp_path, dict(LONG, train={"total_steps": 600, "checkpoint_every": 7, "log_every": 3},
                                          seeds=[0, 1, 2]))
    results = tmp_path / "results"
    lock = seed_dir(results, 0) / "ckpt" / "lock"
    proc = start("sweep", [spec_path, "--profile", "short", "--variant", "baseline", "--jobs", "2",
                           "--results", results, "--learner", FAKE], sleep="0.01")
    wait_until(proc, lambda: has_rows(seed_dir(results, 0)) and holders(lock))
    victim = [p for p in holders(lock) if p != proc.pid]
    assert len(victim) == 1
    os.kill(victim[0], signal.SIGKILL)            # as the OOM killer would
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    assert "3 runs: 1 failed, 2 finished" in out
    assert f"to rerun: {seed_dir(results, 0)}" in err
    info = read_json(seed_dir(results, 0) / "run.json")
    assert info["status"] == "failed" and "SIGKILL" in info["error"]
    assert [status(seed_dir(results, s)) for s in (1, 2)] == ["finished", "finished"]
    assert wait_group_gone(proc.pid) == []
