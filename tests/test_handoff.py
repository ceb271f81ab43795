"""`acbook handoff`: a run's checkpoint carried in git to a machine with no `ckpt/`, resumed there.

SAC's replay buffer is rebuilt by replaying the recorded actions in a fresh env; the resumed run
must equal an uninterrupted one number for number. A handoff that does not match its CSVs or its
spec is refused, naming both."""

import json
import shutil
from pathlib import Path

import pytest

from acbook.cli import main
from acbook.experiments.run import handoff
from acbook.experiments.run import run_seed
from acbook.experiments.spec import load_spec, resolve
from acbook.experiments.store import read_csv

SAC = "specs/sac-humanoid.yaml"


def _numbers(run_dir: Path, name: str) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "steps_per_s"} for row in read_csv(run_dir / f"{name}.csv")]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    spec = resolve(load_spec(SAC), "smoke")
    root = tmp_path_factory.mktemp("whole")
    run_seed(spec, 0, profile="smoke", results=root, progress=False)
    return root / "sac-humanoid/smoke/baseline/seed=0"


def _stopped_with_handoff(tmp_path) -> Path:
    spec = resolve(load_spec(SAC), "smoke")
    r = run_seed(spec, 0, profile="smoke", results=tmp_path, stop_at=200, progress=False)
    assert r.status == "interrupted"
    run_dir = tmp_path / "sac-humanoid/smoke/baseline/seed=0"
    assert main(["handoff", SAC, "--profile", "smoke", "--seed", "0", "--results", str(tmp_path)]) == 0
    shutil.rmtree(run_dir / "ckpt")   # what a fresh clone on another machine has: no local checkpoint
    return run_dir


def test_sac_resumes_from_a_handoff_exactly(tmp_path, uninterrupted):
    run_dir = _stopped_with_handoff(tmp_path)
    info = json.loads((run_dir / handoff.DIR / handoff.INFO).read_text())
    assert [(p["start"], p["stop"]) for p in info["actions"]] == [(0, 200)]
    assert not list((run_dir / handoff.DIR).glob("arrays-*"))     # no buffer storage in the handoff
    assert main(["run", SAC, "--profile", "smoke", "--seed", "0", "--results", str(tmp_path), "--no-progress"]) == 0
    for name in ("episodes", "evals", "updates"):
        assert _numbers(run_dir, name) == _numbers(uninterrupted, name), name
    done = json.loads((run_dir / "run.json").read_text())
    assert done["status"] == "finished" and not (run_dir / handoff.DIR).exists()
    (resume,) = done["resumed"]
    assert resume["from"] == "handoff" and resume["exact"] is True and resume["update"] == 200


def test_a_second_handoff_adds_only_the_new_actions(tmp_path):
    spec = resolve(load_spec(SAC), "smoke")
    run_seed(spec, 0, profile="smoke", results=tmp_path, stop_at=100, progress=False)
    run_dir = tmp_path / "sac-humanoid/smoke/baseline/seed=0"
    first = handoff.write(run_dir)
    first_file = run_dir / handoff.DIR / first["actions"][0]["file"]
    stamp = first_file.stat().st_mtime_ns
    run_seed(spec, 0, profile="smoke", results=tmp_path, stop_at=200, progress=False)
    second = handoff.write(run_dir)
    assert [(p["start"], p["stop"]) for p in second["actions"]] == [(0, 100), (100, 200)]
    assert first_file.stat().st_mtime_ns == stamp   # unchanged, so git stores it once


def test_a_handoff_ahead_of_its_csvs_is_refused_naming_both(tmp_path, capsys):
    run_dir = _stopped_with_handoff(tmp_path)
    lines = (run_dir / "evals.csv").read_text().splitlines()
    (run_dir / "evals.csv").write_text("\n".join(lines[:-1]) + "\n")   # a CSV from an earlier point
    args = ["run", SAC, "--profile", "smoke", "--seed", "0", "--results", str(tmp_path), "--no-progress"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "update 200" in err and "evals.csv has 1 rows, the handoff counts 2" in err and "Traceback" not in err


def test_a_handoff_of_another_spec_is_refused(tmp_path, capsys):
    run_dir = _stopped_with_handoff(tmp_path)
    path = run_dir / handoff.DIR / handoff.INFO
    info = json.loads(path.read_text())
    path.write_text(json.dumps({**info, "spec_hash": "0" * 64}))
    assert main(["run", SAC, "--profile", "smoke", "--seed", "0", "--results", str(tmp_path), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "spec hash 00000000" in err and "Traceback" not in err


def test_a_replay_that_rebuilds_another_buffer_is_refused_unless_approximate(tmp_path, capsys):
    run_dir = _stopped_with_handoff(tmp_path)
    path = run_dir / handoff.DIR / handoff.INFO
    info = json.loads(path.read_text())
    info["buffer_sha256"]["buffer.obs"] = "f" * 64   # as if another MuJoCo build had stepped differently
    path.write_text(json.dumps(info))
    args = ["run", SAC, "--profile", "smoke", "--seed", "0", "--results", str(tmp_path), "--no-progress"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "buffer.obs differ" in err and "--approximate-resume" in err
    assert main(args + ["--approximate-resume"]) == 0
    refused, resume = json.loads((run_dir / "run.json").read_text())["resumed"]   # each attempt is recorded
    assert refused["exact"] is None and resume["from"] == "handoff" and resume["exact"] is False


def test_an_envpool_run_resumes_from_its_handoff_only_when_asked(tmp_path, capsys):
    pytest.importorskip("envpool")
    spec_path = "specs/ppo-humanoid.yaml"
    spec = resolve(load_spec(spec_path), "smoke")
    run_seed(spec, 0, profile="smoke", results=tmp_path, stop_at=512, progress=False)
    run_dir = tmp_path / "ppo-humanoid/smoke/baseline/seed=0"
    assert main(["handoff", spec_path, "--profile", "smoke", "--seed", "0", "--results", str(tmp_path)]) == 0
    shutil.rmtree(run_dir / "ckpt")
    args = ["run", spec_path, "--profile", "smoke", "--seed", "0", "--results", str(tmp_path), "--no-progress"]
    assert main(args) == 1 and "--approximate-resume" in capsys.readouterr().err
    assert main(args + ["--approximate-resume"]) == 0
    info = json.loads((run_dir / "run.json").read_text())
    (resume,) = info["resumed"]
    assert info["status"] == "finished" and resume == {**resume, "from": "handoff", "exact": False, "update": 4}
