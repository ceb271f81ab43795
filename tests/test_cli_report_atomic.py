"""`acbook report` is all or nothing (issue 24, probe 5), through the real command: a report stopped
by Ctrl-C or killed mid-notebook leaves the previous complete report/ as it was (or none), Ctrl-C
exits 130 with one line, and a killed report's staging folder is removed by the next one."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from acbook.experiments.run import run_seed

from killing import cli_env, group_pids
from test_runner import SPEC, smoke, write_spec

pytest.importorskip("papermill")

# A figure first, then (when SLOW is set) a mark that the notebook is under way and a long cell.
NOTEBOOK = """---
jupytext:
  text_representation:
    extension: .md
    format_name: myst
kernelspec:
  display_name: Python 3
  language: python
  name: python3
---

```{code-cell} ipython3
:tags: [parameters]

spec = ""
profile = ""
results = ""
report_dir = "."
allow_stale = False
```

```{code-cell} ipython3
import os, time
from pathlib import Path

(Path(report_dir) / "figure.txt").write_text(os.environ.get("VERSION", "first"))
if os.environ.get("SLOW"):
    Path(os.environ["SLOW"]).write_text("under way")
    time.sleep(120)
```
"""


@pytest.fixture
def project(tmp_path) -> Path:
    write_spec(tmp_path, dict(SPEC, report="nb.md"))
    (tmp_path / "nb.md").write_text(NOTEBOOK)
    assert run_seed(smoke(), 0, profile="smoke", results=tmp_path / "results", progress=False).status == "finished"
    return tmp_path


def report(project: Path, **env) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "acbook", "report", "specs/fake-test.yaml", "--profile", "smoke"],
                            cwd=project, env={**cli_env(), "ACBOOK_ROOT": str(project), **env}, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


def snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())} if folder.exists() else {}


def stop_midway(project: Path, sig: int) -> tuple[subprocess.Popen, str, str]:
    mark = project / "under-way"
    proc = report(project, VERSION="second", SLOW=str(mark))
    deadline = time.time() + 180
    while not mark.exists():
        assert proc.poll() is None and time.time() < deadline, proc.communicate()
        time.sleep(0.1)
    os.killpg(proc.pid, sig)   # Ctrl-C reaches the whole process group: the kernel too
    out, err = proc.communicate(timeout=120)
    return proc, out, err


@pytest.mark.parametrize("previous, sig", [
    (True, signal.SIGINT),
    pytest.param(False, signal.SIGINT, marks=pytest.mark.slow),    # repeats of the first: the slow tier
    pytest.param(True, signal.SIGTERM, marks=pytest.mark.slow)], ids=["over-a-report", "first-report", "SIGTERM"])
def test_ctrl_c_leaves_the_previous_report_and_exits_130_in_one_line(project, previous, sig):
    runs = project / "results" / "fake-test" / "smoke"
    if previous:
        first = report(project)
        out, err = first.communicate(timeout=300)
        assert first.returncode == 0, err
        assert (runs / "report" / "figure.txt").read_text() == "first"
    before = snapshot(runs / "report")
    proc, out, err = stop_midway(project, sig)
    assert proc.returncode == 128 + sig, err
    assert err == f"stopped by {sig.name}\n"     # before: an ipykernel traceback (SIGTERM: the staging left)
    assert snapshot(runs / "report") == before   # before: figure.txt "second" beside the old notebook
    assert not list(runs.glob(".report.*"))      # the staging folder went with it
    assert group_pids(proc.pid) == []            # no kernel left behind


@pytest.mark.slow    # a papermill kernel killed mid-run: the fast tier keeps the Ctrl-C case above
def test_a_killed_report_leaves_the_previous_one_and_the_next_removes_its_staging(project):
    runs = project / "results" / "fake-test" / "smoke"
    first = report(project)
    assert first.communicate(timeout=300) and first.returncode == 0
    before = snapshot(runs / "report")
    proc, out, err = stop_midway(project, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    assert snapshot(runs / "report") == before
    (staging,) = runs.glob(".report.*.tmp")      # the killed one's, with its half-made figure
    assert (staging / "figure.txt").read_text() == "second"
    again = report(project, VERSION="third")
    out, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    assert (runs / "report" / "figure.txt").read_text() == "third"
    assert {p.name for p in runs.iterdir()} == {"baseline", "report"}
