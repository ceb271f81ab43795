"""Issue 23, item 8: the CLI people expect, each through the CLI's own entry point
(`acbook.cli.main`, in this process; `test_cli.py` starts the real `python -m acbook`): --version, help with a purpose, an example and every default, `list`, `config`, `--set`
on config, run and sweep (a variant of its own, recorded in run.json, the spec's own results
untouched), a missing spec name that suggests the file in specs/, and a missing results folder
named as such with the user's own --results in the command it suggests."""

import json
import re
import subprocess
from pathlib import Path

import pytest
import yaml

import acbook
from acbook.cli import build_parser
from acbook.experiments.spec import _NAME, parse_spec, parse_sets, resolve, set_variant_name

from conftest import FAKE
from inproc import run_cli
from test_runner import SPEC, write_spec

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = ("list", "validate", "config", "run", "handoff", "sweep", "report", "stale", "verify", "render")


def acbook_cli(*args, cwd: Path, root: Path | None = None) -> subprocess.CompletedProcess:
    """``acbook ARGS`` in ``cwd``, in this process; ``root``: the project ($ACBOOK_ROOT), default this checkout."""
    return run_cli(*args, cwd=cwd, env={"ACBOOK_ROOT": str(root) if root is not None else None})


def project(tmp_path: Path, spec: dict = SPEC) -> Path:
    write_spec(tmp_path, spec)
    return tmp_path


def test_version_names_the_package_version_and_the_git_commit():
    p = acbook_cli("--version", cwd=ROOT)
    assert p.returncode == 0
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if commit.returncode == 0:   # before: "unrecognized arguments: --version", exit 2
        assert re.fullmatch(rf"acbook {re.escape(acbook.__version__)} \(git {commit.stdout.strip()}, "
                            r"(clean|dirty: \d+\+? changed files?)\)\n", p.stdout), p.stdout
    else:
        assert p.stdout.startswith(f"acbook {acbook.__version__}")


def _subparsers():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return sub.choices


def test_each_command_has_a_purpose_an_example_and_every_default_in_its_help():
    assert set(_subparsers()) == set(COMMANDS)
    for name, parser in _subparsers().items():
        p = acbook_cli(name, "--help", cwd=ROOT)
        assert p.returncode == 0, name
        text = p.stdout
        assert parser.description and parser.description.split("\n")[0] in text, name   # its purpose
        assert re.search(rf"examples:\n  acbook {name}\b", text), name                  # an example
        for action in parser._actions:
            if action.option_strings and action.dest != "help" and action.nargs != 0:
                assert "default" in (action.help or ""), (name, action.dest)             # every default
    profile = {"run": "smoke", "sweep": "smoke", "config": "smoke", "report": "short", "verify": "short",
               "render": "short", "handoff": "full"}
    for name, default in profile.items():
        text = " ".join(acbook_cli(name, "--help", cwd=ROOT).stdout.split())
        assert f"--profile PROFILE the budget: smoke | short | full | ... (default: {default}; run, sweep and " \
               "config default to smoke; report, verify and render to short; handoff to full)" in text, name
    top = acbook_cli("--help", cwd=ROOT).stdout
    assert "--version" in top and "examples:" in top


def test_list_shows_each_spec_with_its_profiles_and_variants_and_names_a_bad_file(tmp_path):
    root = project(tmp_path)
    (root / "specs" / "broken.yaml").write_text("id: broken\nenv: {id: CartPole-v1}\n")
    p = acbook_cli("list", cwd=root, root=root)
    assert p.returncode == 0, p.stderr
    assert p.stdout == ("specs/fake-test.yaml  id fake-test\n"
                        "  profiles: smoke (300 steps x 2 seeds), short (600 steps x 2 seeds), "
                        "full (3,000 steps x 2 seeds)\n"
                        "  variants: baseline, fast\n")
    assert p.stderr.startswith("skipped   specs/broken.yaml: not a valid spec (")   # as `acbook stale` names it

    p = acbook_cli("list", cwd=ROOT)   # this checkout: every spec file in specs/
    assert p.returncode == 0 and p.stderr == ""
    listed = re.findall(r"^(specs/\S+\.yaml)  id ", p.stdout, flags=re.M)
    assert listed == sorted(f"specs/{f.name}" for f in (ROOT / "specs").glob("*.yaml"))


def test_config_prints_the_resolved_spec_as_yaml(tmp_path):
    root = project(tmp_path)
    p = acbook_cli("config", "specs/fake-test.yaml", "--profile", "full", "--variant", "fast",
                   "--set", "algo.gamma=0.5", "--set", "network.hidden=[8, 8]", cwd=root, root=root)
    assert p.returncode == 0, p.stderr
    sets = {"algo.gamma": 0.5, "network.hidden": [8, 8]}
    spec = resolve(parse_spec(yaml.safe_dump(SPEC)), "full", "fast", sets)
    assert yaml.safe_load(p.stdout) == spec.model_dump(mode="json")
    assert spec.train.total_steps == 3000 and spec.algo.actor_lr == 0.01 and spec.algo.gamma == 0.5
    head = p.stdout.splitlines()[:2]
    assert head[0] == ("# specs/fake-test.yaml --profile full --variant fast --set algo.gamma=0.5 "
                       "--set 'network.hidden=[8, 8]'")
    folder = set_variant_name("fast", sets)
    assert head[1] == (f"# spec hash {spec.content_hash()}; runs go to "
                       f"{root / 'results' / 'fake-test' / 'full' / folder}/seed=<k>/")


@pytest.mark.parametrize("command", ["config", "run", "sweep"])
def test_a_bad_set_is_one_line_naming_its_dotted_key(tmp_path, command):
    root = project(tmp_path)
    cases = {"algo.gama=0.5": "acbook: --set algo.gama: unknown key 'algo.gama' (did you mean 'algo.gamma'?)\n",
             "algo.gamma=2": "acbook: --set algo.gamma: must be <= 1, got 2\n",
             "algo.gamma=high": "acbook: --set algo.gamma: expected a number, got 'high'\n",
             "train.total_steps=1.5": "acbook: --set train.total_steps: expected an integer, got 1.5\n",
             "id=other": "acbook: --set id: 'id' cannot be overridden\n",
             "gamma": "acbook: --set: expected key=value, such as algo.gamma=0.99, got 'gamma'\n"}
    for item, line in cases.items():
        p = acbook_cli(command, "specs/fake-test.yaml", "--set", item, cwd=root, root=root)
        assert (p.returncode, p.stderr) == (2, line), item
    assert not (root / "results").exists()


def test_a_set_run_is_a_variant_of_its_own_recorded_in_run_json(tmp_path):
    root = project(tmp_path)
    base = root / "results" / "fake-test" / "smoke"
    p = acbook_cli("run", "specs/fake-test.yaml", "--seed", "0", "--no-progress", "--learner", FAKE,
                   cwd=root, root=root)
    assert p.returncode == 0, p.stderr
    own = {f: f.read_bytes() for f in (base / "baseline").rglob("*") if f.is_file()}
    own_hash = json.loads((base / "baseline" / "seed=0" / "run.json").read_text())["spec_hash"]

    p = acbook_cli("run", "specs/fake-test.yaml", "--seed", "0", "--no-progress", "--learner", FAKE,
                   "--set", "algo.actor_lr=1e-4", cwd=root, root=root)
    assert p.returncode == 0, p.stderr
    run_dir = base / "set-algo_actor_lr-1e-4" / "seed=0"
    assert p.stdout.startswith(f"finished  {run_dir}  ")
    info = json.loads((run_dir / "run.json").read_text())
    assert info["variant"] == "set-algo_actor_lr-1e-4" and info["status"] == "finished"
    assert info["set"] == {"variant": "baseline", "overrides": {"algo.actor_lr": "1e-4"}}
    assert info["spec_hash"] != own_hash
    assert yaml.safe_load((run_dir / "spec.yaml").read_text())["algo"]["actor_lr"] == 1e-4
    assert {f: f.read_bytes() for f in (base / "baseline").rglob("*") if f.is_file()} == own   # untouched

    p = acbook_cli("sweep", "specs/fake-test.yaml", "--seed", "0", "--jobs", "1", "--learner", FAKE,
                   "--set", "algo.gamma=0.5", cwd=root, root=root)
    assert p.returncode == 0, p.stderr
    sets = {"algo.gamma": 0.5}
    for variant in ("baseline", "fast"):
        folder = set_variant_name(variant, sets)
        assert re.fullmatch(_NAME, folder) and folder.startswith("set-" if variant == "baseline" else "fast-set-")
        info = json.loads((base / folder / "seed=0" / "run.json").read_text())
        assert info["set"] == {"variant": variant, "overrides": sets} and info["variant"] == folder
    assert sorted(d.name for d in base.iterdir()) == sorted(
        ["baseline", "set-algo_actor_lr-1e-4", set_variant_name("baseline", sets), set_variant_name("fast", sets)])
    assert {f: f.read_bytes() for f in (base / "baseline").rglob("*") if f.is_file()} == own


def test_set_variant_names_are_folder_names_and_never_shared():
    names = {}
    for items in (["algo.actor_lr=1e-4"], ["algo.actor_lr=1e+4"], ["algo.actor_lr=1e_4"], ["algo.gamma=0.9"],
                  ["network.hidden=[32, 32]"], ["network.hidden=[32,32,32]"], ["env.id=Pendulum-v1"],
                  ["algo.gamma=0.9", "algo.actor_lr=1e-4"], ["algo.actor_lr=" + "1" * 400]):
        sets = parse_sets(items)
        for variant in ("baseline", "fast"):
            name = set_variant_name(variant, sets)
            assert re.fullmatch(_NAME, name) and len(name) <= 255, name
            assert names.setdefault(name, (variant, tuple(items))) == (variant, tuple(items)), name
    assert set_variant_name("baseline", parse_sets(["algo.actor_lr=1e-4"])) == "set-algo_actor_lr-1e-4"


def test_a_missing_spec_name_suggests_the_file_in_specs(tmp_path):
    root = project(tmp_path)
    write_spec(root, dict(SPEC, id="fake-other"))
    for arg, hint in (("fake-test", "specs/fake-test.yaml"), ("fake-test.yaml", "specs/fake-test.yaml"),
                      ("fake-tset", "specs/fake-test.yaml or specs/fake-other.yaml"),   # the closest first
                      ("specs/fake-othr.yaml", "specs/fake-other.yaml or specs/fake-test.yaml")):
        for command in ("validate", "run", "config"):
            p = acbook_cli(command, arg, cwd=root, root=root)
            assert p.returncode == 1   # before: "no such spec file: fake-test", nothing more
            assert f"no such spec file: {arg} (did you mean {hint}?)" in p.stderr, (command, p.stderr)
    p = acbook_cli("validate", "nothing-like-it", cwd=root, root=root)
    assert p.stderr == "1 error in nothing-like-it:\n  <top level>: no such spec file: nothing-like-it\n"


def test_a_missing_results_folder_is_named_with_the_users_own_results(tmp_path):
    root = project(tmp_path, dict(SPEC, report="report.md"))
    (root / "report.md").write_text("# a report\n")
    elsewhere = tmp_path / "elsewhere"
    p = acbook_cli("verify", "specs/fake-test.yaml", "--profile", "smoke", "--results", elsewhere, cwd=root, root=root)
    assert (p.returncode, p.stderr) == (1, f"acbook: no finished results under {elsewhere}/fake-test/smoke/ to verify "
                                           f"(no such folder); make them with `acbook sweep specs/fake-test.yaml "
                                           f"--profile smoke --results {elsewhere}`\n")
    pytest.importorskip("papermill")
    p = acbook_cli("report", "specs/fake-test.yaml", "--results", elsewhere, cwd=root, root=root)
    # before: "1 error in specs/fake-test.yaml:\n  profile: no results under ...; run `acbook sweep ...` first"
    assert (p.returncode, p.stderr) == (1, f"acbook: no results under {elsewhere}/fake-test/short/ to report "
                                           f"(no such folder); make them with `acbook sweep specs/fake-test.yaml "
                                           f"--profile short --results {elsewhere}`\n")


def test_render_of_a_missing_run_suggests_the_run_with_the_users_own_results(tmp_path):
    root = project(tmp_path)
    elsewhere = tmp_path / "elsewhere"
    p = acbook_cli("render", "specs/fake-test.yaml", "--results", elsewhere, cwd=root, root=root)
    run_json = elsewhere / "fake-test" / "short" / "baseline" / "seed=0" / "run.json"
    assert (p.returncode, p.stderr) == (1, f"acbook: {run_json} is missing: there is no run here; make it with "
                                           f"`acbook run specs/fake-test.yaml --profile short --variant baseline "
                                           f"--seed 0 --results {elsewhere}`\n")
