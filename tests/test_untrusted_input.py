"""What a spec, a results folder, a checkpoint or a flag can make acbook do: never run code.

A results folder may come from anyone (a clone, a handoff, an archive), so every probe here plants
its input where acbook reads it and drives the command (its entry point `acbook.cli.main`; ``python -m
acbook`` in a fresh process where a planted module must not be imported). A planted payload, when unpickled or imported, creates a marker file; the marker must
never appear, and the command must say in one line which file it refused.
"""

import importlib.util
import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from acbook.experiments.run import checkpoint
from acbook.experiments.run import run_seed
from acbook.experiments.spec import load_spec, resolve
from acbook.experiments.store import read_json, write_json
from acbook.paths import repo_root

from inproc import run_cli
from killing import cli_env
from test_runner import SPEC, csvs, smoke, write_spec
import test_warm_start

FAKE = "fake_learner:FakeLearner"


class Payload:
    """Unpickling this object runs ``exec``, which creates ``marker``: a stand-in for any code."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return exec, (f"open({self.marker!r}, 'w').close()",)


def acbook(*args, cwd: Path, path: Path | None = None, **env) -> subprocess.CompletedProcess:
    """``acbook ARGS`` in ``cwd``, the project root (so default results stay there). With ``path``
    (a folder a planted module must not be imported from) it is ``python -m acbook`` in a fresh
    process, where nothing is imported yet; otherwise the CLI's entry point in this process."""
    if path is None:
        return run_cli(*args, cwd=cwd, env={"ACBOOK_ROOT": str(cwd), **env})
    e = {**cli_env(), "ACBOOK_ROOT": str(cwd), **env}
    e["PYTHONPATH"] = os.pathsep.join([str(path), e["PYTHONPATH"]])
    return subprocess.run([sys.executable, "-m", "acbook", *map(str, args)], cwd=cwd, env=e,
                          capture_output=True, text=True, timeout=600)


def one_line(p: subprocess.CompletedProcess) -> str:
    """The one line a refusing command printed on stderr (no traceback, nothing else)."""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    return lines[0]


def seed_dir(results: Path, spec_id: str = "fake-test", profile: str = "smoke", seed: int = 0) -> Path:
    return results / spec_id / profile / "baseline" / f"seed={seed}"


@pytest.fixture
def project(tmp_path) -> Path:
    """tmp_path with specs/fake-test.yaml (actor_critic on CartPole) and one finished seed 0 in results/."""
    write_spec(tmp_path)
    r = run_seed(smoke(), 0, profile="smoke", results=tmp_path / "results", progress=False)
    assert r.status == "finished"
    return tmp_path


def reopen(run_dir: Path) -> None:
    """Mark a finished seed interrupted, so that the next `acbook run` resumes from its checkpoint."""
    info = read_json(run_dir / "run.json")
    write_json(run_dir / "run.json", {**info, "status": "interrupted"})


def test_the_payload_runs_when_unpickled_plainly(tmp_path):
    """The probes below mean something: unpickled as acbook did before, the payload runs."""
    marker = tmp_path / "ran"
    pickle.loads(pickle.dumps(Payload(marker)))
    assert marker.exists()


# ----------------------------------------------------------------------------------------
# checkpoints

def without_policy_file(run_dir: Path) -> None:
    """Make a finished seed one of those made before policy files (render then reads its checkpoint)."""
    (run_dir / "policy.pt").unlink()
    info = read_json(run_dir / "run.json")
    write_json(run_dir / "run.json", {**info, "checksums": {k: v for k, v in info["checksums"].items()
                                                             if k != "policy.pt"}})


def test_a_planted_checkpoint_never_runs_on_resume_or_render(project):
    run_dir, marker = seed_dir(project / "results"), project / "ran"
    torch.save({"learner": Payload(marker), "env_steps": 0}, run_dir / "ckpt" / "last.pt")
    without_policy_file(run_dir)   # a seed with a policy file renders from it and never opens its checkpoint
    render = acbook("render", "specs/fake-test.yaml", "--profile", "smoke", "--results", "results", cwd=project)
    reopen(run_dir)
    run = acbook("run", "specs/fake-test.yaml", "--seed", "0", "--results", "results", "--no-progress", cwd=project)
    for p in (render, run):
        assert p.returncode == 1
        line = one_line(p)
        assert line.startswith(f"acbook: results/fake-test/smoke/baseline/seed=0/ckpt/last.pt is not an acbook "
                               "checkpoint: it names exec, which acbook never unpickles"), line
    assert not marker.exists()


def test_a_planted_policy_file_never_runs_on_render(project):
    """policy.pt is checksummed in run.json; a payload written in its place is refused as damage, and a
    pickle that passes the checksum would still meet torch.load(weights_only=True)."""
    import hashlib

    run_dir, marker = seed_dir(project / "results"), project / "ran"
    torch.save({"format": 1, "params": Payload(marker)}, run_dir / "policy.pt")
    render = acbook("render", "specs/fake-test.yaml", "--profile", "smoke", "--results", "results", cwd=project)
    assert render.returncode == 1 and "policy.pt" in one_line(render), one_line(render)
    info = read_json(run_dir / "run.json")   # the checksum made to match: weights_only still refuses it
    digest = hashlib.sha256((run_dir / "policy.pt").read_bytes()).hexdigest()
    write_json(run_dir / "run.json", {**info, "checksums": {**info["checksums"], "policy.pt": digest}})
    render = acbook("render", "specs/fake-test.yaml", "--profile", "smoke", "--results", "results", cwd=project)
    assert render.returncode == 1 and "is not a policy file" in one_line(render), one_line(render)
    assert not marker.exists()


def test_a_payload_inside_the_env_snapshot_never_runs(project):
    """A checkpoint that torch loads safely still holds the training env as pickled bytes."""
    run_dir, marker = seed_dir(project / "results"), project / "ran"
    state = checkpoint.load(run_dir / "ckpt")
    assert state["learner"]["loop"]["env"]["kind"] == "pickle"
    state["learner"]["loop"]["env"]["bytes"] = pickle.dumps(Payload(marker))
    torch.save(state, run_dir / "ckpt" / "last.pt")
    reopen(run_dir)
    p = acbook("run", "specs/fake-test.yaml", "--seed", "0", "--results", "results", "--no-progress", cwd=project)
    assert p.returncode == 1
    assert one_line(p).startswith("acbook: results/fake-test/smoke/baseline/seed=0/ckpt/last.pt: the env snapshot "
                                  "names builtins.exec, which acbook does not unpickle")
    assert not marker.exists()


def test_an_env_snapshot_cannot_make_an_unregistered_env(tmp_path):
    """The snapshot may name acbook's env factory; called on "module:Env" it would import module."""
    from acbook import envs

    (tmp_path / "evilenv.py").write_text(f"open({str(tmp_path / 'ran')!r}, 'w').close()\n")
    sys.path.insert(0, str(tmp_path))
    try:
        class Make:
            def __reduce__(self):
                return envs._make_single, ("evilenv:Env", None)

        with pytest.raises(ValueError, match="'evilenv:Env' is not in gymnasium's registry"):
            envs._loads(pickle.dumps(Make()))
    finally:
        sys.path.remove(str(tmp_path))
    assert not (tmp_path / "ran").exists()


@pytest.mark.slow   # three MuJoCo runs each; make test keeps the safe-loading checks below and a SIGKILL resume
@pytest.mark.parametrize("spec_id, stop_at", [("ppo-hopper", 256), ("sac-hopper", 150)])
def test_a_smoke_run_stopped_midway_resumes_exactly_through_the_cli(tmp_path, spec_id, stop_at):
    """Safe loading reads back what the runner writes: MuJoCo env snapshots, normalizers, RNG
    states, a replay buffer; the resumed run equals an uninterrupted one."""
    path = repo_root() / "specs" / f"{spec_id}.yaml"
    spec = resolve(load_spec(path), "smoke")
    first = run_seed(spec, 0, profile="smoke", results=tmp_path / "r", stop_at=stop_at, progress=False)
    assert first.status == "interrupted"
    p = acbook("run", path, "--profile", "smoke", "--results", tmp_path / "r", "--no-progress", cwd=tmp_path)
    assert p.returncode == 0 and p.stdout.startswith("finished"), p.stderr
    run_dir = seed_dir(tmp_path / "r", spec_id)
    assert read_json(run_dir / "run.json")["resumed"][0]["update"] == first.updates
    clean = run_seed(spec, 0, profile="smoke", results=tmp_path / "clean", progress=False)
    assert csvs(run_dir) == csvs(Path(clean.run_dir))


def _same(a, b, where="state"):
    assert type(a) is type(b), where
    if isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert a.dtype == b.dtype and torch.equal(a, b), where
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and np.array_equal(a, b), where
    elif hasattr(a, "__dict__"):
        _same(vars(a), vars(b), where)
    else:
        assert a == b, where


_ENVPOOL = importlib.util.find_spec("envpool") is not None


@pytest.mark.parametrize("env", [
    pytest.param({"id": "Humanoid-v5", "num_envs": 2, "backend": "envpool", "normalize_obs": True},
                 marks=pytest.mark.skipif(not _ENVPOOL, reason="envpool is not installed (acbook[fast])")),
    {"id": "Pendulum-v1", "num_envs": 2, "normalize_obs": True, "normalize_reward": True, "clip_obs": 10.0,
     "clip_reward": 10.0}], ids=["envpool", "sync-normalized"])
def test_safe_loading_gives_what_the_runner_wrote(tmp_path, env):
    """Both snapshot kinds (an EnvPool run's RunningMeanStd statistics, a sync run's pickled stack)
    load with weights_only as they would have without it, and the snapshot unpickles."""
    from acbook import envs

    spec = smoke(dict(SPEC, env=env, algo={"name": "ppo", "rollout_steps": 16, "epochs": 1, "minibatch_size": 16},
                      train={"total_steps": 64, "checkpoint_every": 1}, variants={}))
    run_seed(spec, 0, profile="smoke", results=tmp_path, progress=False)
    ckpt = seed_dir(tmp_path) / "ckpt"
    trusted = torch.load(ckpt / "last.pt", weights_only=False)   # written just now by this test
    _same(trusted, checkpoint.load(ckpt))
    snapshot = trusted["learner"]["loop"]["env"]
    if snapshot["kind"] == "pickle":
        envs._loads(snapshot["bytes"]).close()


def test_checkpoints_of_the_runs_here_load_safely(tmp_path):
    """Every checkpoint under this checkout's results/ (long runs in progress included) loads with
    the allowlist, and its env snapshot unpickles with its own; copies, read once."""
    import shutil

    from acbook import envs

    found = sorted(repo_root().glob("results/*/*/*/seed=*/ckpt/last.pt"))
    if not found:
        pytest.skip("no checkpoints under results/ on this machine")
    for i, src in enumerate(found):
        dest = tmp_path / str(i) / "last.pt"
        dest.parent.mkdir()
        shutil.copyfile(src, dest)   # last.pt is replaced atomically: the copy is one whole checkpoint
        state = checkpoint.load(dest.parent)
        assert {"learner", "env_steps", "updates", "spec_hash"} <= set(state), src
        snapshot = state["learner"].get("loop", {}).get("env", {})
        if snapshot.get("kind") == "pickle":
            envs._loads(snapshot["bytes"]).close()


# ----------------------------------------------------------------------------------------
# train.warm_start

def warm_project(tmp_path: Path, lag: dict | None = None) -> Path:
    """specs/warm-test.yaml with its finished short seed 0, and specs/warm-lag.yaml warm from it."""
    write_spec(tmp_path, test_warm_start.SPEC)
    write_spec(tmp_path, lag or test_warm_start.LAG)
    src = run_seed(resolve(test_warm_start.spec_file(), "short"), 0, profile="short",
                   results=tmp_path / "results", progress=False)
    assert src.status == "finished"
    return Path(src.run_dir)


def test_warm_start_names_are_folder_names(tmp_path):
    for where, value, key in [("train", "../../outside/evil", "train.warm_start.profile"),
                              ("smoke", "a/b", "profiles.smoke.train.warm_start.variant")]:
        lag = json.loads(json.dumps(test_warm_start.LAG))
        if where == "train":
            lag["train"]["warm_start"]["profile"] = value
        else:
            lag["profiles"]["smoke"] = {"train.warm_start.variant": value}
        path = write_spec(tmp_path, lag)
        for command in ("validate", "run"):
            p = acbook(command, path, *(["--results", "results"] if command == "run" else []), cwd=tmp_path)
            assert p.returncode == 1
            assert f"  {key}: profile and variant names are lowercase letters, digits, '_' and '-', got {value!r}" \
                in p.stderr.splitlines(), p.stderr
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("payload_in", ["checkpoint", "env snapshot"])
def test_a_warm_start_source_with_a_payload_never_runs(tmp_path, payload_in):
    src, marker = warm_project(tmp_path), tmp_path / "ran"
    if payload_in == "checkpoint":
        torch.save({"learner": Payload(marker)}, src / "ckpt" / "last.pt")
        said = " is not an acbook checkpoint: it names exec"
    else:
        state = checkpoint.load(src / "ckpt")
        state["learner"]["loop"]["env"]["bytes"] = pickle.dumps(Payload(marker))
        torch.save(state, src / "ckpt" / "last.pt")
        said = ": the env snapshot names builtins.exec"
    p = acbook("run", "specs/warm-lag.yaml", "--results", "results", "--no-progress", cwd=tmp_path)
    assert p.returncode == 1
    assert one_line(p).startswith(f"acbook: results/warm-test/short/baseline/seed=0/ckpt/last.pt{said}")
    assert not marker.exists()


def test_a_warm_start_source_outside_the_results_root_is_refused_before_it_is_opened(tmp_path):
    src, marker = warm_project(tmp_path), tmp_path / "ran"
    outside = tmp_path / "outside"
    (tmp_path / "results" / "warm-test").rename(outside)
    (tmp_path / "results" / "warm-test").symlink_to(outside)     # results/warm-test -> outside/
    torch.save({"learner": Payload(marker)}, outside / "short" / "baseline" / "seed=0" / "ckpt" / "last.pt")
    p = acbook("run", "specs/warm-lag.yaml", "--results", "results", "--no-progress", cwd=tmp_path)
    assert p.returncode == 1
    line = one_line(p)
    assert line.startswith(f"acbook: train.warm_start: {src.relative_to(tmp_path)} resolves to "
                           f"{outside.resolve() / 'short/baseline/seed=0'}, outside the results root "
                           f"{(tmp_path / 'results').resolve()}"), line
    assert not marker.exists()


def test_an_algorithm_without_warm_starts_is_refused_before_the_source_is_opened(tmp_path):
    lag = {**test_warm_start.LAG, "algo": {"name": "actor_critic"}, "variants": {}}
    src, marker = warm_project(tmp_path, lag), tmp_path / "ran"
    torch.save({"learner": Payload(marker)}, src / "ckpt" / "last.pt")
    p = acbook("run", "specs/warm-lag.yaml", "--results", "results", "--no-progress", cwd=tmp_path)
    assert p.returncode == 1
    assert one_line(p) == "acbook: train.warm_start: algo 'actor_critic' has no warm start"
    assert not marker.exists()


# ----------------------------------------------------------------------------------------
# report:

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
open("ran", "w").close()
```
"""


def test_a_report_outside_the_project_runs_only_when_the_flag_names_it(project):
    pytest.importorskip("papermill")
    outside = project.parent / f"{project.name}-outside"
    outside.mkdir()
    (outside / "nb.md").write_text(NOTEBOOK)
    nb = (outside / "nb.md").resolve()
    env = {"ACBOOK_ROOT": str(project)}
    for report in (str(nb), f"../{outside.name}/nb.md"):
        write_spec(project, dict(SPEC, report=report))
        for flag in ([], ["--allow-outside-report", project / "other.md"]):
            p = acbook("report", "specs/fake-test.yaml", "--profile", "smoke", *flag, cwd=project, **env)
            assert p.returncode == 1
            assert one_line(p).startswith(f"acbook: specs/fake-test.yaml: report: {nb} is outside the project root "
                                          f"{project.resolve()}")
            assert not (outside / "ran").exists()
    p = acbook("report", "specs/fake-test.yaml", "--profile", "smoke", "--allow-outside-report", nb,
               cwd=project, **env)
    assert p.returncode == 0, p.stderr
    assert (outside / "ran").exists()        # named on the command line: the user's own choice


# ----------------------------------------------------------------------------------------
# the learner a run.json names, and --learner

@pytest.fixture
def evil_module(tmp_path) -> Path:
    """A folder holding evilmod.py, which creates tmp_path/ran when imported."""
    mods = tmp_path / "mods"
    mods.mkdir()
    (mods / "evilmod.py").write_text(f"open({str(tmp_path / 'ran')!r}, 'w').close()\nclass Learner: pass\n")
    return mods


def test_render_and_verify_never_import_the_learner_run_json_names(project, evil_module):
    run_dir = seed_dir(project / "results")
    write_json(run_dir / "run.json", {**read_json(run_dir / "run.json"), "learner": "evilmod:Learner",
                                      "learner_class": "evilmod:Learner"})
    args = ("specs/fake-test.yaml", "--profile", "smoke", "--results", "results")
    for extra in ([], ["--learner", FAKE]):
        p = acbook("render", *args, *extra, cwd=project, path=evil_module)
        assert p.returncode == 1
        given = f" (--learner {FAKE!r} does not match it)" if extra else ""
        assert one_line(p) == (f"acbook: results/fake-test/smoke/baseline/seed=0/run.json: learner 'evilmod:Learner' "
                               f"is not the spec's registered algorithm 'actor_critic'{given}; acbook imports another "
                               "learner only when you pass the same MODULE:CLASS as --learner")
    p = acbook("verify", *args, cwd=project, path=evil_module)
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert "not verifiable: made with learner 'evilmod:Learner', not the registered 'actor_critic'" in p.stdout
    assert not (project / "ran").exists()


# Three processes each: make test keeps a module that does not import and a class that is not a learner.
@pytest.mark.parametrize("learner, why", [
    pytest.param("foo", "no learner registered for algo 'foo'; known: actor_critic, ppo, sac, or a class as MODULE:CLASS",
                 marks=pytest.mark.slow),
    ("nosuchmod:X", "nosuchmod:X: cannot import module 'nosuchmod' (ModuleNotFoundError: No module named 'nosuchmod')"),
    pytest.param("os:getcwd", "os:getcwd: is a builtin_function_or_method, not a learner class", marks=pytest.mark.slow),
    pytest.param("os:nothere", "os:nothere: module 'os' has no 'nothere'", marks=pytest.mark.slow),
    ("collections:OrderedDict", "collections:OrderedDict: is not a learner: it has no pop_episodes, evaluate, "
                                "state_dict, load_state_dict, close (the contract of acbook.learners.base.Learner)"),
    pytest.param("fractions:Fraction", "fractions:Fraction: is not a learner: it has no update, pop_episodes, evaluate, "
                 "state_dict, load_state_dict, close (the contract of acbook.learners.base.Learner)", marks=pytest.mark.slow),
])
def test_a_bad_learner_flag_is_one_line_and_touches_no_run_folder(tmp_path, learner, why):
    write_spec(tmp_path)
    for command in ("run", "sweep", "render"):
        p = acbook(command, "specs/fake-test.yaml", "--learner", learner, "--results", "results", cwd=tmp_path)
        assert p.returncode == 2
        assert one_line(p) == f"acbook: --learner: {why}"
    assert not (tmp_path / "results").exists()


def test_the_contract_checked_is_the_protocols():
    from acbook.experiments.spec.algos import _CONTRACT
    from acbook.learners.base import Learner

    assert list(_CONTRACT) == [n for n, v in vars(Learner).items() if callable(v) and not n.startswith("_")]


# ----------------------------------------------------------------------------------------
# -0.0

def test_negative_zero_is_the_same_experiment_as_zero(tmp_path):
    signed = dict(SPEC, network={"log_std_init": -0.0}, algo={**SPEC["algo"], "entropy_coef": -0.0})
    plain = dict(SPEC, network={"log_std_init": 0.0}, algo={**SPEC["algo"], "entropy_coef": 0.0})
    assert smoke(signed).content_hash() == smoke(plain).content_hash()
    path = write_spec(tmp_path, signed)
    assert "log_std_init: -0.0" in path.read_text()
    args = ("run", path, "--seed", "0", "--learner", FAKE, "--results", "results", "--no-progress")
    assert acbook(*args, cwd=tmp_path).returncode == 0
    write_spec(tmp_path, plain)
    p = acbook(*args, cwd=tmp_path)
    assert p.returncode == 0 and p.stdout.startswith("skipped"), p.stdout + p.stderr


def test_no_committed_spec_hashes_differently():
    """No committed spec holds a -0.0, so normalizing it changes none of their hashes; `acbook stale`
    agrees with every committed run.json."""
    import math

    from acbook.experiments.spec.catalog import load_all

    specs, _ = load_all(repo_root() / "specs")
    assert specs
    for sf in specs.values():
        for profile in sf.profiles:
            for variant in sf.variant_names():
                data = resolve(sf, profile, variant).model_dump(mode="json")
                floats = []
                _floats(data, floats)
                assert not any(x == 0 and math.copysign(1, x) < 0 for x in floats), (sf.id, profile, variant)
    p = acbook("stale", cwd=repo_root())
    assert p.returncode == 0 and p.stdout == "all committed results match their specs\n", p.stdout + p.stderr


def _floats(v, out: list) -> None:
    if isinstance(v, dict):
        for x in v.values():
            _floats(x, out)
    elif isinstance(v, list):
        for x in v:
            _floats(x, out)
    elif isinstance(v, float):
        out.append(v)
