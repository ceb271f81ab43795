"""The command's checks: seeds, duplicate ids, a missing --root, stale results in `report`,
one project-root rule for results and report paths, `acbook verify`, Ray task resources."""

import shutil
from pathlib import Path

import pytest

from acbook.cli import main
from acbook.experiments.store import read_json, write_json
from acbook.experiments.store.integrity import checksums

from test_runner import SPEC, smoke, write_spec

TESTS = Path(__file__).parent
REPORT = TESTS.parent / "book" / "reports" / "experiment.md"


@pytest.fixture
def project(tmp_path, monkeypatch, register_fake):
    """A project root (ACBOOK_ROOT) with specs/fake-test.yaml; the working directory is elsewhere."""
    monkeypatch.setenv("ACBOOK_ROOT", str(tmp_path))
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    return write_spec(tmp_path)


@pytest.mark.parametrize("seed, why", [("-1", "a seed must be in [0, 2**32), got -1"),
                                       (str(2**32), "a seed must be in [0, 2**32), got 4294967296"),
                                       ("1e20", "expected an integer seed, got '1e20'")])
def test_the_cli_refuses_seeds_outside_uint32(project, capsys, seed, why):
    with pytest.raises(SystemExit) as info:
        main(["run", str(project), "--seed", seed])
    assert info.value.code == 2 and why in capsys.readouterr().err
    assert not (project.parent.parent / "results").exists()


def test_two_specs_with_one_id_are_refused_by_validate_and_stale(project, capsys):
    shutil.copy(project, project.with_name("copy.yaml"))
    assert main(["validate", str(project)]) == 1
    err = capsys.readouterr().err
    assert f"id: 'fake-test' is also the id of {project.with_name('copy.yaml')}; each spec needs its own id" in err
    assert main(["run", str(project), "--seed", "0"]) == 1              # nothing runs under a shared id
    assert main(["stale"]) == 1
    assert "stale     specs: id 'fake-test' is declared by 2 files: copy.yaml, fake-test.yaml" in capsys.readouterr().out


def test_stale_on_a_missing_root_is_an_error(tmp_path, capsys):
    assert main(["stale", "--root", str(tmp_path / "nonexistent")]) == 1
    assert f"acbook: --root {tmp_path / 'nonexistent'}: no such folder" in capsys.readouterr().err


def test_results_default_to_the_project_root_whatever_the_cwd(project):
    assert main(["run", str(project), "--seed", "0", "--no-progress"]) == 0
    root = project.parent.parent
    assert (root / "results" / "fake-test" / "smoke" / "baseline" / "seed=0" / "run.json").exists()
    assert not Path("results").exists()                                # not under the working directory


def stale_fake_results(project):
    assert main(["sweep", str(project), "--jobs", "1"]) == 0
    write_spec(project.parent.parent, dict(SPEC, variants={"fast": {"algo.actor_lr": 0.02}}, report=str(REPORT)))


@pytest.mark.slow    # two papermill reports: test_cli.py's report test stays in the fast tier
def test_report_refuses_stale_results_unless_allowed_and_then_says_so(project, capsys):
    pytest.importorskip("papermill")
    write_spec(project.parent.parent, dict(SPEC, report=str(REPORT)))
    stale_fake_results(project)
    capsys.readouterr()
    assert main(["report", str(project), "--profile", "smoke"]) == 1
    err = capsys.readouterr().err
    assert "acbook: 2 stale result(s) under" in err and "fast/seed=0: spec hash" in err and "--allow-stale" in err
    assert main(["report", str(project), "--profile", "smoke", "--allow-stale"]) == 0
    out = project.parent.parent / "results" / "fake-test" / "smoke" / "report"
    import nbformat

    nb = nbformat.read(out / "experiment.ipynb", as_version=4)
    tables = [o["data"]["text/markdown"] for c in nb.cells for o in c.get("outputs", [])
              if "text/markdown" in o.get("data", {})]
    # found, final scores, per-seed time and speed, provenance: every table flagged
    assert len(tables) == 4 and all(t.startswith("**Built from stale results (STALE: includes seeds") for t in tables)
    csv = (out / "final_scores.csv").read_text().splitlines()
    assert csv[0].endswith(",stale_seeds") and csv[1].startswith("baseline,") and csv[1].endswith(",")
    assert csv[2].startswith("fast,") and csv[2].endswith(",0 1")


@pytest.mark.slow    # another papermill report
def test_report_resolves_its_notebook_against_the_project_root(project, capsys):
    pytest.importorskip("papermill")
    root = project.parent.parent
    shutil.copy(TESTS / "report_tiny.md", root / "report_tiny.md")
    write_spec(root, dict(SPEC, report="report_tiny.md"))
    assert main(["run", str(project), "--seed", "0", "--no-progress"]) == 0
    assert main(["report", str(project), "--profile", "smoke"]) == 0    # cwd is elsewhere/
    assert (root / "results" / "fake-test" / "smoke" / "report" / "report_tiny.ipynb").exists()


def test_verify_reruns_committed_seeds_and_names_the_first_difference(project, capsys):
    results = project.parent.parent / "results"
    assert main(["sweep", str(project), "--jobs", "1"]) == 0
    capsys.readouterr()
    assert main(["verify", str(project), "--profile", "smoke", "--sample", "2"]) == 0
    out = capsys.readouterr().out
    for variant in ("baseline", "fast"):       # one seed of each variant first
        assert (f"identical {results}/fake-test/smoke/{variant}/seed=0: episodes.csv, evals.csv identical; "
                "updates.csv identical except steps_per_s") in out
    assert "2 of 2 re-run seeds identical to the committed results" in out

    d = results / "fake-test" / "smoke" / "baseline" / "seed=0"   # a result another code could have made
    lines = (d / "evals.csv").read_text().splitlines(keepends=True)
    lines[2] = lines[2].replace(",", ",1", 1)
    (d / "evals.csv").write_text("".join(lines))
    info = read_json(d / "run.json")
    write_json(d / "run.json", dict(info, checksums=checksums(d)))   # consistent with its checksums
    assert main(["verify", str(project), "--profile", "smoke"]) == 1
    out = capsys.readouterr().out
    assert f"DIFFERS   {d}: {d / 'evals.csv'}: line 3 differs:\n  committed {lines[2].strip()}" in out
    assert "0 of 1 re-run seeds identical" in out


def test_verify_max_steps_reruns_a_prefix_and_compares_only_that(project, capsys):
    results = project.parent.parent / "results"
    assert main(["run", str(project), "--seed", "0", "--no-progress"]) == 0   # 300 steps, 10 per update
    d = results / "fake-test" / "smoke" / "baseline" / "seed=0"
    lines = (d / "evals.csv").read_text().splitlines(keepends=True)    # evals at 0, 200 and 300 steps
    assert [ln.split(",")[0] for ln in lines[1:]] == ["0", "200", "300"]
    lines[-1] = lines[-1].replace(",", ",1", 1)                         # change the eval at 300 steps only
    (d / "evals.csv").write_text("".join(lines))
    write_json(d / "run.json", dict(read_json(d / "run.json"), checksums=checksums(d)))
    capsys.readouterr()
    assert main(["verify", str(project), "--profile", "smoke", "--max-steps", "200"]) == 0
    out = capsys.readouterr().out
    assert f"identical {d}: the first 200 env steps: episodes.csv, evals.csv identical" in out
    assert main(["verify", str(project), "--profile", "smoke"]) == 1   # the whole run still differs
    assert "line 4 differs" in capsys.readouterr().out
    with pytest.raises(SystemExit) as info:
        main(["verify", str(project), "--max-steps", "0"])
    assert info.value.code == 2 and "expected a whole number of env steps >= 1, got '0'" in capsys.readouterr().err


def _scale_first_eval(d: Path, factor: float) -> str:
    """Multiply the committed eval at step 0 by ``factor`` (checksums kept consistent); its new line."""
    lines = (d / "evals.csv").read_text().splitlines(keepends=True)
    cells = lines[1].rstrip("\n").split(",")
    cells[1] = repr(float(cells[1]) * factor)
    lines[1] = ",".join(cells) + "\n"
    (d / "evals.csv").write_text("".join(lines))
    write_json(d / "run.json", dict(read_json(d / "run.json"), checksums=checksums(d)))
    return lines[1].strip()


def test_runs_record_their_cpu_kernels(project):
    from acbook.kernels import cpu_kernels

    assert main(["run", str(project), "--seed", "0", "--no-progress"]) == 0
    info = read_json(project.parent.parent / "results" / "fake-test" / "smoke" / "baseline" / "seed=0" / "run.json")
    assert info["kernels"] == [cpu_kernels()] == [info["provenance"]["machine"]["kernels"]]
    assert set(cpu_kernels()) == {"cpu_capability", "bfloat16_native"}


def test_verify_on_other_cpu_kernels_accepts_float_rounding_and_nothing_more(project, capsys):
    from acbook.kernels import cpu_kernels

    assert main(["run", str(project), "--seed", "0", "--no-progress"]) == 0
    d = project.parent.parent / "results" / "fake-test" / "smoke" / "baseline" / "seed=0"
    other = {"cpu_capability": "OTHER", "bfloat16_native": True}
    write_json(d / "run.json", dict(read_json(d / "run.json"), kernels=[other]))
    first_row = int((d / "updates.csv").read_text().splitlines()[1].split(",")[1])
    _scale_first_eval(d, 1 + 1e-7)                       # what another CPU's sums could give
    capsys.readouterr()
    assert main(["verify", str(project), "--profile", "smoke"]) == 0
    out = capsys.readouterr().out
    here = cpu_kernels()["cpu_capability"]
    assert (f"rounding  {d}: the same up to float rounding: every number of the first {first_row:,} env steps "
            f"within 1.0e-07 relative (CPU kernels of the committed run: OTHER with native bfloat16; here: {here}")\
        in out
    assert "0 of 1 re-run seeds identical to the committed results, 1 the same up to float rounding" in out

    line = _scale_first_eval(d, 1 + 1e-2)                # what another computation gives
    assert main(["verify", str(project), "--profile", "smoke"]) == 1
    out = capsys.readouterr().out
    assert (f"DIFFERS   {d}: {d / 'evals.csv'}: line 2, column 'mean_return' differs by 9.9e-03 relative "
            f"(more than float rounding, 0.001): committed {line.split(',')[1]}") in out
    assert "0 of 1 re-run seeds identical" in out and "float rounding (other" not in out


def test_verify_on_the_committed_runs_kernels_wants_every_byte(project, capsys):
    assert main(["run", str(project), "--seed", "0", "--no-progress"]) == 0
    d = project.parent.parent / "results" / "fake-test" / "smoke" / "baseline" / "seed=0"
    line = _scale_first_eval(d, 1 + 1e-7)
    capsys.readouterr()
    assert main(["verify", str(project), "--profile", "smoke"]) == 1
    assert f"DIFFERS   {d}: {d / 'evals.csv'}: line 2 differs:\n  committed {line}" in capsys.readouterr().out


def test_verify_stops_at_the_first_resume_of_an_env_that_resumes_approximately(tmp_path):
    from types import SimpleNamespace as NS

    from acbook.experiments.store.verify import exact_until

    (tmp_path / "updates.csv").write_text("update,env_step\n3,30\n6,60\n9,90\n")
    info = {"resumed": [{"update": 7}, {"update": 9}]}
    envpool = NS(env=NS(backend="envpool", vectorization="sync"))
    assert exact_until(tmp_path, info, envpool) == 60          # the last row logged before update 7
    assert exact_until(tmp_path, info, NS(env=NS(backend="gymnasium", vectorization="sync"))) is None
    assert exact_until(tmp_path, {}, envpool) is None          # never resumed: all of it
    sync = NS(env=NS(backend="gymnasium", vectorization="sync"))
    carried = {"resumed": [{"update": 4, "exact": True}, {"update": 7, "exact": False}]}
    assert exact_until(tmp_path, carried, sync) == 60          # a handoff whose replay was not exact


def test_verify_refuses_what_it_cannot_verify(project, capsys):
    results = project.parent.parent / "results"
    assert main(["verify", str(project), "--profile", "smoke"]) == 1
    assert f"acbook: no finished results under {results}/fake-test/smoke/ to verify" in capsys.readouterr().err
    assert main(["run", str(project), "--seed", "0", "--no-progress"]) == 0
    write_spec(project.parent.parent, dict(SPEC, algo={"name": "actor_critic", "rollout_steps": 5, "gamma": 0.5}))
    assert main(["verify", str(project), "--profile", "smoke"]) == 1
    assert "not verifiable: spec hash" in capsys.readouterr().out


def test_ray_tasks_ask_for_what_the_spec_needs():
    from acbook.experiments.sweep.ray_backend import task_resources

    cpu = smoke()
    assert task_resources(cpu) == {"num_cpus": 1.0, "num_gpus": 0.0}
    assert task_resources(cpu, threads=4) == {"num_cpus": 4.0, "num_gpus": 0.0}
    cuda = smoke(dict(SPEC, train={**SPEC["train"], "device": "cuda"}))
    assert task_resources(cuda) == {"num_cpus": 1.0, "num_gpus": 1.0}
    auto = smoke(dict(SPEC, train={**SPEC["train"], "device": "auto"}))
    assert task_resources(auto, cluster_gpus=0)["num_gpus"] == 0.0
    assert task_resources(auto, cluster_gpus=2)["num_gpus"] == 1.0


def test_ray_tasks_ask_for_the_threads_the_spec_sets():
    from acbook.experiments.spec import load_spec, resolve
    from acbook.experiments.sweep.ray_backend import task_resources

    humanoid = resolve(load_spec("specs/ppo-humanoid.yaml"), "full")   # train.threads 2, EnvPool env.threads 2
    assert task_resources(humanoid)["num_cpus"] == 2.0
    wide = humanoid.model_copy(update={"env": humanoid.env.model_copy(update={"threads": 6})})
    assert task_resources(wide)["num_cpus"] == 6.0          # EnvPool's threads, more than torch's
    assert task_resources(smoke(dict(SPEC, train={**SPEC["train"], "threads": 3})))["num_cpus"] == 3.0
