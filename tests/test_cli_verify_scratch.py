"""`acbook verify`'s scratch (issue 24, probe 8), through the real command: SIGTERM and SIGINT remove
it (one line, 143 / 130), and a verify killed with SIGKILL leaves it to the next verify, which
removes it, but not the scratch of a verify still running.

The subprocess registers the fake learner as `actor_critic` (a sitecustomize only these tests put on
its path), so the committed seed, made here the same way, is verifiable and its rerun slow enough
to be stopped midway. TMPDIR points at the test's own folder: no other verify's scratch is touched."""

import fcntl
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from acbook.experiments.run import run_seed
from acbook.experiments.spec import load_spec, resolve

from killing import TESTS
from test_runner import SPEC, write_spec

LONG = dict(SPEC, train={"total_steps": 3000, "checkpoint_every": 7, "log_every": 3}, seeds=[0])
HOOK = '''
from acbook.experiments.spec import algos
algos.ALGORITHMS["actor_critic"] = algos.Algorithm(algos.ALGORITHMS["actor_critic"].section, "fake_learner:FakeLearner")
'''


@pytest.fixture
def project(tmp_path, register_fake):
    spec = write_spec(tmp_path, LONG)
    assert run_seed(resolve(load_spec(spec), "short"), 0, profile="short", results=tmp_path / "results",
                    progress=False).status == "finished"
    (tmp_path / "hook").mkdir()
    (tmp_path / "hook" / "sitecustomize.py").write_text(HOOK)
    (tmp_path / "tmp").mkdir()
    return tmp_path


def verify(project: Path, sleep: str = "0") -> subprocess.Popen:
    path = os.pathsep.join([str(project / "hook"), str(TESTS), os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, PYTHONPATH=path, ACBOOK_FAKE_SLEEP=sleep, TMPDIR=str(project / "tmp"),
               ACBOOK_ROOT=str(project))
    return subprocess.Popen([sys.executable, "-m", "acbook", "verify", "specs/fake-test.yaml", "--results", "results"],
                            cwd=project, env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)


def scratch(project: Path) -> list[Path]:
    return sorted((project / "tmp").glob("acbook-verify-*"))


def midway(project: Path) -> subprocess.Popen:
    proc = verify(project, sleep="0.02")
    deadline = time.time() + 120
    while not any(len((d / "updates.csv").read_text().splitlines()) > 3 for s in scratch(project)
                  for d in s.glob("fake-test/short/baseline/seed=0") if (d / "updates.csv").exists()):
        assert proc.poll() is None and time.time() < deadline, proc.communicate()
        time.sleep(0.05)
    return proc


def test_a_verify_that_runs_to_the_end_says_identical_and_leaves_no_scratch(project):
    proc = verify(project)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert out.splitlines()[-1] == "1 of 1 re-run seeds identical to the committed results"
    assert scratch(project) == []


@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGINT, marks=pytest.mark.slow)],
                         ids=["SIGTERM", "SIGINT"])   # SIGINT cleaned up before too: the slow tier
def test_a_signal_removes_the_scratch(project, sig):
    proc = midway(project)
    (held,) = scratch(project)
    assert (held / ".owner").exists()
    os.kill(proc.pid, sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    assert err == f"stopped by {sig.name}\n"
    assert scratch(project) == []        # before: SIGTERM left it, checkpoints and CSVs included


def test_the_next_verify_removes_a_killed_ones_scratch_and_only_that(project):
    proc = midway(project)
    (killed,) = scratch(project)
    proc.kill()
    proc.communicate()
    assert killed.exists() and (killed / "fake-test").exists()   # SIGKILL: nothing could clean up
    alive = project / "tmp" / "acbook-verify-alive"            # a verify still running elsewhere
    alive.mkdir()
    with open(alive / ".owner", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        nolock = project / "tmp" / "acbook-verify-nolock"      # no owner file: not known to be acbook's
        nolock.mkdir()
        proc = verify(project)
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
    assert scratch(project) == [alive, nolock]
