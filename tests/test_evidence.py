"""acbook.experiments.evidence: smoke trains into a scratch folder, short reads committed results
and names what is missing, full launches or resumes through the runner."""

from pathlib import Path

import pytest

import acbook.experiments.evidence as ev
from acbook.experiments.runner import run_spec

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
