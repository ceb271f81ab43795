"""Issue 23, item 8: every command that specs/README.md's examples show names a spec that exists and
runs, through the CLI's entry point (acbook.cli.main, in this process). The cheap ones (list, validate, config, stale,
--version, each command's --help) run as written; the runs and what reads their results run in the
slow tier at the smoke profile, with --results in a temporary folder (before: the examples named
specs/cartpole-ac.yaml, which does not exist)."""

import re
import shlex
import subprocess
from pathlib import Path

import pytest

from acbook.cli import build_parser

from inproc import run_cli

ROOT = Path(__file__).resolve().parents[1]
CHEAP = ("list", "validate", "config", "stale", "--version")


def examples() -> list[list[str]]:
    """The argv (after `acbook`) of each command line in specs/README.md's bash blocks."""
    text = (ROOT / "specs" / "README.md").read_text()
    out = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("acbook "):
                out.append(shlex.split(line)[1:])
    return out


def acbook(*args, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """``acbook ARGS`` in this checkout, through the CLI's entry point in this process."""
    return run_cli(*args, cwd=cwd, env={"ACBOOK_ROOT": None})


def test_the_examples_name_specs_that_exist_and_parse():
    cmds = examples()
    assert {c[0] for c in cmds} >= {"list", "validate", "config", "run", "sweep", "report", "stale", "verify",
                                    "render", "--version"}
    for argv in cmds:
        for arg in argv:
            if arg.endswith(".yaml"):
                assert (ROOT / arg).is_file(), f"specs/README.md: `acbook {' '.join(argv)}` names {arg}"
        if argv[0] != "--version":
            build_parser().parse_args(argv)   # exits 2 on an unknown flag


def test_the_cheap_examples_run_as_written():
    for argv in examples():
        if argv[0] in CHEAP:
            p = acbook(*argv)
            assert p.returncode == 0, (argv, p.stdout, p.stderr)
            assert p.stdout, argv
        else:
            p = acbook(argv[0], "--help")
            assert p.returncode == 0 and f"acbook {argv[0]}" in p.stdout, argv


def at_smoke(argv: list[str], results: Path) -> list[str]:
    """``argv`` at the smoke profile with --results ``results`` (a Ray sweep on a local instance)."""
    out, skip = [], False
    for arg in argv:
        if skip:
            skip = False
            continue
        if arg in ("--profile", "--address"):
            skip = True
            continue
        out.append(arg)
    return [*out, "--profile", "smoke", "--results", str(results)]


@pytest.mark.slow
def test_the_run_examples_run_at_smoke_in_a_temporary_results_folder(tmp_path):
    results = tmp_path / "results"
    cmds = [c for c in examples() if c[0] not in CHEAP]
    for argv in cmds:
        if argv[0] in ("report", "render"):   # they read a finished run of their spec: make it first
            spec = next(a for a in argv if a.endswith(".yaml"))
            assert acbook("run", spec, "--seed", "0", "--no-progress", "--profile", "smoke", "--results",
                          results).returncode == 0
        if argv[0] == "report":
            pytest.importorskip("papermill")
        if argv[0] == "sweep" and "ray" in argv:
            pytest.importorskip("ray")
        p = acbook(*at_smoke(argv, results))
        if argv[0] == "render" and p.returncode == 1 and "offscreen" in p.stderr.lower():
            continue   # no offscreen GL here: the command said so in one line
        assert p.returncode == 0, (argv, p.stdout, p.stderr)
