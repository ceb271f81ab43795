"""acbook.book.evidence: smoke trains into a scratch folder, short reads committed results
and names what is missing, full launches or resumes through the runner."""

from pathlib import Path

import numpy as np
import pytest

import acbook.experiments.store as ev_artifacts
import acbook.book.evidence as ev
from acbook.experiments.run import run_spec

from test_runner import SPEC, write_spec


@pytest.fixture
def project(tmp_path, monkeypatch, register_fake):
    """specs/fake-test.yaml (fake learner) with results/ under tmp_path."""
    monkeypatch.setattr(ev, "results_dir", lambda: tmp_path / "results")
    return write_spec(tmp_path)


def test_smoke_trains_every_variant_into_a_scratch_folder(project, tmp_path):
    got = ev.evidence(project, "smoke")
    assert set(got.runs) == {"baseline", "fast"}
    assert set(got.seeds("fast")) == {0, 1}
    assert got.results != tmp_path / "results" and not (tmp_path / "results").exists()
    run = got.seeds()[0]["run"]
    assert run["status"] == "finished" and run["env_steps"] >= SPEC["profiles"]["smoke"]["train.total_steps"]


def test_short_reads_committed_results_and_names_what_is_missing(project, tmp_path):
    run_spec(project, "short", seeds=[0], results=tmp_path / "results", progress=False)
    with pytest.raises(ev.MissingResults) as e:
        ev.evidence(project, "short", variants=["baseline"])
    msg = str(e.value)
    assert "baseline/seed=1" in msg and "baseline/seed=0" not in msg
    assert "acbook sweep specs/fake-test.yaml --profile short --variant baseline`" in msg   # the variants asked for
    run_spec(project, "short", seeds=[1], results=tmp_path / "results", progress=False)
    got = ev.evidence(project, "short", variants=["baseline"])
    assert set(got.runs) == {"baseline"} and set(got.seeds()) == {0, 1}
    assert got.results == tmp_path / "results"


def test_full_launches_then_reads(project, tmp_path):
    got = ev.evidence(project, "full", variants=["fast"])
    assert set(got.seeds("fast")) == {0, 1}
    assert all(Path(tmp_path / "results" / "fake-test" / "full" / "fast" / f"seed={s}" / "run.json").exists()
               for s in (0, 1))
    again = ev.evidence(project, "full", variants=["fast"])   # finished seeds are read, not re-run
    assert again.seeds("fast")[0]["run"]["ended"] == got.seeds("fast")[0]["run"]["ended"]


def test_unknown_profile():
    with pytest.raises(ValueError, match="unknown profile 'tiny'"):
        ev.evidence("ppo-humanoid", "tiny")


# ----------------------------------------------------------------------------------------
# evidence_so_far: runs that may be unfinished, read without starting anything

def _no_launch(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("evidence_so_far started a run")
    monkeypatch.setattr(ev, "run_seed", refuse)
    monkeypatch.setattr(ev, "sweep", refuse)


def _tree(root: Path) -> dict:
    return {p: p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_so_far_reads_an_unfinished_full_run_without_launching(project, tmp_path, monkeypatch):
    spec = ev.resolve(ev.load_spec(project), "full")
    r = ev.run_seed(spec, 0, profile="full", results=tmp_path / "results", stop_at=1000, progress=False)
    assert r.status == "interrupted"
    before = _tree(tmp_path / "results")
    _no_launch(monkeypatch)
    got = ev.evidence_so_far(project, "full", variants=["baseline"])
    assert _tree(tmp_path / "results") == before                 # nothing written, nothing resumed
    seed0, seed1 = got.progress["baseline"]
    assert (seed0.seed, seed0.status, seed0.finished) == (0, "interrupted", False)
    run = got.seeds()[0]
    assert seed0.env_steps == run["run"]["env_steps"] == 1000      # the stop's checkpoint ...
    assert run["updates"][-1]["env_step"] == 990                   # ... after the last logged row
    assert seed0.total_steps == 3000 and 0 < seed0.fraction < 1
    assert run["evals"] and run["episodes"] and run["run"]["status"] == "interrupted"
    assert (seed1.seed, seed1.status, seed1.env_steps) == (1, "not started", 0)
    assert set(got.seeds()) == {0}                                # only seeds with a run.json


def test_so_far_reads_a_run_whose_last_row_is_half_written(project, tmp_path, monkeypatch):
    spec = ev.resolve(ev.load_spec(project), "full")
    ev.run_seed(spec, 0, profile="full", results=tmp_path / "results", stop_at=500, progress=False)
    d = tmp_path / "results" / "fake-test" / "full" / "baseline" / "seed=0"
    rows = (d / "updates.csv").read_text().splitlines()
    with open(d / "updates.csv", "a") as f:                       # a writer caught mid-row
        f.write(rows[-1][: len(rows[-1]) // 2])
    _no_launch(monkeypatch)
    got = ev.evidence_so_far(project, "full", variants=["baseline"])
    run = got.seeds()[0]
    assert len(run["updates"]) == len(rows) - 1                   # the header is not a row; the half row is left out
    assert run["updates"][-1]["env_step"] == int(rows[-1].split(",")[1])
    assert got.progress["baseline"][0].env_steps == max(run["run"]["env_steps"], run["evals"][-1]["env_step"],
                                                        run["updates"][-1]["env_step"])


def test_so_far_checks_a_finished_seed_and_refuses_a_damaged_one(project, tmp_path, monkeypatch):
    spec = ev.resolve(ev.load_spec(project), "full")
    ev.run_seed(spec, 0, profile="full", results=tmp_path / "results", progress=False)
    ev.run_seed(spec, 1, profile="full", results=tmp_path / "results", stop_at=1000, progress=False)
    _no_launch(monkeypatch)
    got = ev.evidence_so_far(project, "full", variants=["baseline"])
    done, part = got.progress["baseline"]
    assert done.finished and done.fraction == 1 and done.env_steps >= 3000
    assert part.status == "interrupted"
    evals = tmp_path / "results" / "fake-test" / "full" / "baseline" / "seed=0" / "evals.csv"
    evals.write_text(evals.read_text().replace("\n0,", "\n0,1", 1))
    with pytest.raises(ev_artifacts.DamagedFile, match=r"seed=0/evals.csv changed after the seed finished"):
        ev.evidence_so_far(project, "full", variants=["baseline"])


def test_so_far_names_a_variant_with_no_run(project, tmp_path, monkeypatch):
    spec = ev.resolve(ev.load_spec(project), "full")
    ev.run_seed(spec, 0, profile="full", results=tmp_path / "results", stop_at=500, progress=False)
    _no_launch(monkeypatch)
    with pytest.raises(ev.MissingResults, match=r"no run of fast; start one with `acbook run specs/fake-test.yaml "
                                                r"--profile full --variant fast --seed 0`"):
        ev.evidence_so_far(project, "full", variants=["baseline", "fast"])


def test_so_far_reads_another_results_root(project, tmp_path, monkeypatch):
    """A chapter at smoke reads its stand-ins from the scratch folder evidence() trained them in."""
    smoke = ev.evidence(project, "smoke", variants=["baseline"])
    _no_launch(monkeypatch)
    got = ev.evidence_so_far(project, "smoke", variants=["baseline"], results=smoke.results)
    assert got.results == smoke.results and all(p.finished for p in got.progress["baseline"])
    assert not (tmp_path / "results").exists()


def test_eval_readings_of_an_unfinished_run(project, tmp_path, monkeypatch):
    """aggregate.eval_at reads a point only once the run has evaluated there; eval_curve against
    seconds leaves out an evaluation logged before the update row that would time it."""
    from acbook.experiments import stats as agg

    spec = ev.resolve(ev.load_spec(project), "full")
    ev.run_seed(spec, 0, profile="full", results=tmp_path / "results", stop_at=1000, progress=False)
    run = ev.evidence_so_far(project, "full", variants=["baseline"]).seeds()[0]
    evals = {r["env_step"]: r["mean_return"] for r in run["evals"]}
    assert agg.eval_at(run, 200) == evals[200]
    assert agg.eval_at(run, 300) == (evals[200] + evals[400]) / 2
    assert agg.eval_at(run, 2000) is None                            # not reached yet
    curve = agg.eval_curve(run)
    assert list(curve["x"]) == sorted(evals) and list(curve["std"]) == [r["std_return"] for r in run["evals"]]
    last = run["updates"][-1]["env_step"]
    assert run["evals"][-1]["env_step"] > last                       # the stop's evaluation, at 1,000 > 990
    timed = agg.eval_curve(run, x="seconds")
    kept = [r["mean_return"] for r in run["evals"] if r["env_step"] <= last]
    assert list(timed["mean"]) == kept and len(kept) == len(run["evals"]) - 1
    assert (np.diff(timed["x"]) > 0).all()
