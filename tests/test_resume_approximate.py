"""An EnvPool run resumes only when asked (`acbook run --approximate-resume`), and run.json says so."""

import json

import pytest

from acbook.cli import main
from acbook.experiments.run import run_seed
from acbook.experiments.spec import load_spec, resolve

pytest.importorskip("envpool")

SPEC = "specs/ppo-humanoid.yaml"


def test_envpool_run_resumes_only_with_the_flag_and_records_it(tmp_path, capsys):
    spec = resolve(load_spec(SPEC), "smoke")
    first = run_seed(spec, 0, profile="smoke", results=tmp_path, stop_at=512, progress=False)
    assert first.status == "interrupted" and first.updates == 4
    run_dir = tmp_path / "ppo-humanoid/smoke/baseline/seed=0"

    args = ["run", SPEC, "--profile", "smoke", "--seed", "0", "--results", str(tmp_path), "--no-progress"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "EnvPool run" in err and "--approximate-resume" in err and "Traceback" not in err
    assert json.loads((run_dir / "run.json").read_text())["status"] == "interrupted"   # refused: untouched

    assert main(args + ["--approximate-resume"]) == 0
    info = json.loads((run_dir / "run.json").read_text())
    assert info["status"] == "finished" and info["env_steps"] == 1024
    (resume,) = info["resumed"]
    assert resume["update"] == 4 and resume["env_step"] == 512 and resume["exact"] is False
