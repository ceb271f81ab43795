"""A chapter's run evidence, chosen by its ``profile`` parameter. See chapter 11.

- ``smoke``: the spec's smoke profile, trained now into a fresh temporary folder (seconds);
- ``short``: the committed results under ``results/<id>/short/``, read as they are (nothing runs);
- ``full``: the spec's full profile, launched or resumed through the runner in ``results/``, then read.

Every finished seed is checked against its checksums on the way (`aggregate.load_runs`).
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from acbook.experiments.aggregate import load_runs
from acbook.experiments.runner import run_seed
from acbook.experiments.spec import BASELINE, SpecFile, load_spec, resolve
from acbook.experiments.sweep import sweep
from acbook.paths import results_dir, specs_dir


CHAPTER_PROFILES = ("smoke", "short", "full")   # what each means here: the module docstring


class MissingResults(Exception):
    """The committed results a chapter reads are not all there."""


@dataclass
class Evidence:
    """The runs of one spec at one profile: ``runs[variant][seed]`` as `aggregate.load_runs` gives them."""

    spec_file: SpecFile
    profile: str
    results: Path
    runs: dict

    def seeds(self, variant: str = BASELINE) -> dict:
        return self.runs[variant]


def _scratch() -> Path:
    path = Path(tempfile.mkdtemp(prefix="acbook-smoke-"))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def evidence(spec: str | Path, profile: str, variants: list[str] | None = None) -> Evidence:
    """The runs of ``spec`` (a file, or a name under specs/) for a chapter at ``profile``.

    ``variants``: the variants read (default: all, baseline first). At ``short`` every seed of
    each must be committed and finished, or MissingResults names the folder and the command.
    """
    if profile not in CHAPTER_PROFILES:
        raise ValueError(f"unknown profile {profile!r}; expected one of {', '.join(CHAPTER_PROFILES)}")
    path = Path(spec) if Path(spec).suffix else specs_dir() / f"{spec}.yaml"
    sf = load_spec(path)
    names = variants or sf.variant_names()
    if profile == "smoke":
        results = _scratch()
        for v in names:
            s = resolve(sf, "smoke", v)
            for seed in s.seeds:
                run_seed(s, seed, profile="smoke", variant=v, results=results, progress=False)
    elif profile == "full":
        results = results_dir()
        done = sweep(sf, "full", results=results, variants=names)
        failed = [r for r in done if r.status not in ("finished", "skipped")]
        if failed:
            raise MissingResults("; ".join(f"{r.run_dir}: {r.status} {r.error or ''}".strip() for r in failed))
    else:
        results = results_dir()
    runs = load_runs(sf.id, profile, results)
    missing = [(v, s) for v in names for s in resolve(sf, profile, v).seeds if s not in runs.get(v, {})]
    if missing:
        where = results / sf.id / profile
        listed = ", ".join(f"{v}/seed={s}" for v, s in missing)
        only = f" --variant {' '.join(dict.fromkeys(v for v, _ in missing))}" if variants else ""
        raise MissingResults(f"{where}/ lacks finished runs: {listed}; run `acbook sweep specs/{path.name} "
                             f"--profile {profile}{only}` (it resumes where they stopped)")
    return Evidence(sf, profile, results, {v: runs[v] for v in names})
