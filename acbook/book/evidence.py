"""A chapter's run evidence, chosen by its ``profile`` parameter. See chapter 11.

- ``smoke``: the spec's smoke profile, trained now into a fresh temporary folder (seconds);
- ``short``: the committed results under ``results/<id>/short/``, read as they are (nothing runs);
- ``full``: the spec's full profile, launched or resumed through the runner in ``results/``, then read.

Every finished seed is checked against its checksums on the way (`aggregate.load_runs`).

:func:`evidence_so_far` reads runs that may be unfinished (a long ``full`` run between sittings)
without starting anything, and says how far each seed has got (:class:`SeedProgress`).
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from acbook.experiments.run import run_seed
from acbook.experiments.spec import BASELINE, PROFILES, SpecFile, load_spec, resolve
from acbook.experiments.stats import load_runs
from acbook.experiments.store.layout import RunPath, seed_folder
from acbook.experiments.sweep import sweep
from acbook.paths import results_dir, specs_dir


class MissingResults(Exception):
    """The committed results a chapter reads are not all there."""


@dataclass
class Evidence:
    """The runs of one spec at one profile: ``runs[variant][seed]`` as `aggregate.load_runs` gives them."""

    spec_file: SpecFile
    profile: str
    results: Path
    runs: dict
    progress: dict = field(default_factory=dict)   # {variant: [SeedProgress]}: evidence_so_far only

    def seeds(self, variant: str = BASELINE) -> dict:
        return self.runs[variant]


@dataclass(frozen=True)
class SeedProgress:
    """How far one seed of a run has got, so a page can say it while the run is unfinished."""

    variant: str
    seed: int
    status: str         # run.json's (running | interrupted | failed | finished), or "not started"
    env_steps: int      # the last env step its CSVs logged (or run.json's, if that is further)
    total_steps: int    # the budget: the profile's train.total_steps
    run_dir: Path

    @property
    def finished(self) -> bool:
        return self.status == "finished"

    @property
    def fraction(self) -> float:
        """Share of the budget done, in [0, 1]."""
        return min(1.0, self.env_steps / self.total_steps)


def logged_steps(run: dict) -> int:
    """The furthest env step a seed has logged: its last updates.csv or evals.csv row, or
    run.json's ``env_steps`` (written at each checkpoint, so it can lag the CSVs)."""
    rows = [r.get("env_step") for k in ("updates", "evals") for r in run.get(k, [])[-1:]]
    return int(max([run["run"].get("env_steps") or 0, *(x for x in rows if isinstance(x, (int, float)))]))


def _scratch() -> Path:
    path = Path(tempfile.mkdtemp(prefix="acbook-smoke-"))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def _spec_path(spec: str | Path) -> Path:
    return Path(spec) if Path(spec).suffix else specs_dir() / f"{spec}.yaml"


def evidence(spec: str | Path, profile: str, variants: list[str] | None = None) -> Evidence:
    """The runs of ``spec`` (a file, or a name under specs/) for a chapter at ``profile``.

    ``variants``: the variants read (default: all, baseline first). At ``short`` every seed of
    each must be committed and finished, or MissingResults names the folder and the command.
    """
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; expected one of {', '.join(PROFILES)}")
    path = _spec_path(spec)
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
        listed = ", ".join(f"{v}/{seed_folder(s)}" for v, s in missing)
        only = f" --variant {' '.join(dict.fromkeys(v for v, _ in missing))}" if variants else ""
        raise MissingResults(f"{where}/ lacks finished runs: {listed}; run `acbook sweep specs/{path.name} "
                             f"--profile {profile}{only}` (it resumes where they stopped)")
    return Evidence(sf, profile, results, {v: runs[v] for v in names})


def evidence_so_far(spec: str | Path, profile: str = "full", variants: list[str] | None = None,
                    results: str | Path | None = None) -> Evidence:
    """The runs of ``spec`` at the run profile ``profile`` as they stand, finished or not.

    Read-only: nothing is launched or resumed and nothing is written (a run may be writing its
    CSVs meanwhile; a half-written last row is left out). ``runs[variant][seed]`` holds every seed
    with a run.json, as `aggregate.load_runs` gives them; a finished seed is checked against its
    checksums first (a damaged one raises `DamagedFile`), an unfinished one has none to check.
    ``progress[variant]`` lists every seed of the profile, those not started included.
    ``results``: the results root (default: the project's ``results/``; a chapter at ``smoke``
    passes the scratch folder of its stand-ins). MissingResults when a variant has no seed at all.
    """
    path = _spec_path(spec)
    sf = load_spec(path)
    names = variants or sf.variant_names()
    results = Path(results) if results is not None else results_dir()
    runs = load_runs(sf.id, profile, results, finished_only=False)
    progress, empty = {}, []
    for v in names:
        s = resolve(sf, profile, v)
        have = runs.get(v, {})
        seeds = list(dict.fromkeys([*s.seeds, *sorted(have)]))
        progress[v] = [SeedProgress(v, k, have[k]["run"].get("status", "?") if k in have else "not started",
                                    logged_steps(have[k]) if k in have else 0, int(s.train.total_steps),
                                    RunPath(sf.id, profile, v, k, results).dir) for k in seeds]
        if not have:
            empty.append(v)
    if empty:
        raise MissingResults(f"{results / sf.id / profile}/ has no run of {', '.join(empty)}; start one with "
                             f"`acbook run specs/{path.name} --profile {profile} --variant {empty[0]} --seed "
                             f"{resolve(sf, profile, empty[0]).seeds[0]}`")
    return Evidence(sf, profile, results, {v: runs[v] for v in names}, progress)


def policy_so_far(e: Evidence, p: SeedProgress):
    """(:class:`acbook.policy.Policy`, env steps, source) of one seed of ``e`` as it stands: a
    finished seed's policy file, else the policy inside its committed resume checkpoint
    (``acbook handoff``; checked against the run as a resume checks it); None when it has neither.
    Read-only, like :func:`evidence_so_far`. See chapter 11."""
    from acbook import policy
    from acbook.experiments.run import handoff

    if p.finished and (p.run_dir / policy.FILE).is_file():
        return policy.load(p.run_dir / policy.FILE), p.env_steps, "policy file"
    if not handoff.exists(p.run_dir):
        return None
    run = e.runs[p.variant][p.seed]
    rows = {k: len(run[k]) for k in ("updates", "evals", "episodes")}
    state = handoff.load(p.run_dir, run["run"]["spec_hash"], rows)
    spec = resolve(e.spec_file, e.profile, p.variant)
    return policy.from_checkpoint(state, spec), int(state["env_steps"]), "resume checkpoint"
