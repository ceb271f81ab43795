"""`acbook report` with the real report notebook (book/reports/experiment.md), run by papermill
on a copy of a few committed short results in a temporary results folder."""

import json
import shutil
from datetime import datetime
from pathlib import Path

import pytest

from acbook.cli import main
from acbook.experiments.spec import load_spec, resolve

ROOT = Path(__file__).resolve().parents[1]
SPEC = "specs/breakit-cartpole.yaml"
COMMITTED = ROOT / "results" / "breakit-cartpole" / "short"
VARIANTS, SEEDS = ("baseline", "shared_backbone"), (0, 1, 2)
FIGURES = ("curves.png", "curves_seconds.png", "curves_per_variant.png", "final_scores.png")


def copy_runs(results: Path) -> None:
    for v in VARIANTS:
        for s in SEEDS:
            src = COMMITTED / v / f"seed={s}"
            if not (src / "run.json").exists():
                pytest.skip(f"no committed results in {src}")
            shutil.copytree(src, results / "breakit-cartpole" / "short" / v / src.name,
                            ignore=shutil.ignore_patterns("ckpt"))


@pytest.mark.slow    # the real report notebook, executed: test_cli.py's report test stays fast
def test_report_notebook_writes_figures_and_the_executed_notebook(tmp_path, monkeypatch, capsys):
    pytest.importorskip("papermill")
    nbformat = pytest.importorskip("nbformat")
    monkeypatch.chdir(ROOT)  # the spec's `report` path is relative to the project root
    results = tmp_path / "results"
    copy_runs(results)
    assert main(["report", SPEC, "--profile", "short", "--results", str(results)]) == 0
    out = results / "breakit-cartpole" / "short" / "report"
    assert f"report    {out / 'experiment.ipynb'}" in capsys.readouterr().out
    for name in FIGURES:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert (out / "final_scores.csv").read_text().splitlines()[0].startswith("variant,seeds,iqm")
    seeds_csv = (out / "seeds.csv").read_text().splitlines()
    assert seeds_csv[0] == "variant,seed,env_steps,wall_clock_s,steps_per_s,final_return"
    assert len(seeds_csv) == 1 + len(VARIANTS) * len(SEEDS)
    for line in seeds_csv[1:]:   # training seconds fit inside the run's recorded start and end
        v, s, steps, seconds, rate, _ = line.split(",")
        run = json.loads((COMMITTED / v / f"seed={s}" / "run.json").read_text())
        elapsed = (datetime.fromisoformat(run["ended"]) - datetime.fromisoformat(run["started"])).total_seconds()
        assert 0 < float(seconds) <= elapsed + 1, line            # + 1: the timestamps are whole seconds
        assert float(rate) == pytest.approx(int(steps) / float(seconds), rel=1e-5)
    html = (out / "experiment.html").read_text()
    assert html.count('src="data:image/png;base64,') == len(FIGURES)   # every figure inside the page
    assert "<script" not in html

    nb = nbformat.read(out / "experiment.ipynb", as_version=4)
    injected = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
    assert injected and f'results = "{results}"' in injected[0].source
    text = "".join(o.get("text", "") + o.get("data", {}).get("text/markdown", "")
                   for c in nb.cells for o in c.get("outputs", []))
    assert "| shared_backbone | 3 | 3, 4, 5, 6, 7, 8, 9 | — |" in text  # found, missing, hashes ok
    assert "no finished results for: no_baseline_bootstrapped, slow_critic, aggressive_actor, td_advantage" in text
    shared_hash = resolve(load_spec(SPEC), "short", "shared_backbone").content_hash()
    assert "torch 2." in text and f"| {shared_hash[:12]} |" in text  # provenance from run.json
    assert not any(o.get("output_type") == "error" for c in nb.cells for o in c.get("outputs", []))
