"""Stage 4 of the pipeline, sweep: every variant (baseline included) x seed of a spec, on a process
pool (`workers`) or on Ray (`ray_backend`).

Each job is `acbook.experiments.run.run_seed`, so finished seeds are skipped and killed ones resume. Every
run dir is checked before anything starts: a sweep that would overwrite results of a
different spec or learner does not start at all; a seed whose run.json is damaged fails alone.
SIGINT/SIGTERM stop the sweep (`workers`); a worker killed by the OS fails only its own seed.
See specs/README.md.
"""

from __future__ import annotations

import sys
from pathlib import Path

from acbook.experiments.run import signals
from acbook.experiments.run import RunBusy, RunResult, check_run_dir, mark_dead, run_dir_for, run_seed
from acbook.experiments.spec import Spec, SpecFile, resolve, set_variant_name
from acbook.experiments.store import DamagedFile
from acbook.paths import results_dir


def sweep_jobs(spec_file: SpecFile, profile: str, variants: list[str] | None = None,
               seeds: list[int] | None = None, sets: dict | None = None) -> list[tuple[str, int, Spec]]:
    """(variant, seed, resolved spec) for every variant x seed, baseline first. With `sets` (the
    command line's --set), each variant with them applied, in the folder `set_variant_name` names."""
    jobs = []
    for variant in variants or spec_file.variant_names():
        spec = resolve(spec_file, profile, variant, sets)
        folder = set_variant_name(variant, sets) if sets else variant
        jobs += [(folder, s, spec) for s in (seeds if seeds is not None else spec.seeds)]
    return jobs


def _record(spec_file: SpecFile, folder: str, sets: dict | None) -> dict | None:
    """run.json's ``set`` for the job in variant folder `folder` (None without --set)."""
    if not sets:
        return None
    base = next(v for v in spec_file.variant_names() if set_variant_name(v, sets) == folder)
    return {"variant": base, "overrides": dict(sets)}


def _job(spec: Spec, seed: int, profile: str, variant: str, results: str, force: bool,
         learner: str | None, sys_path: list[str], overrides: dict | None = None) -> RunResult:
    for p in reversed(sys_path):          # so a worker can import the learner the driver could
        if p not in sys.path:
            sys.path.insert(0, p)
    try:
        return run_seed(spec, seed, profile=profile, variant=variant, results=results, force=force,
                        progress=False, learner=learner, overrides=overrides)
    except RunBusy as e:   # another process runs this seed now: not a failure of this one
        return RunResult(str(run_dir_for(spec, profile, variant, seed, results)), "busy", error=str(e))
    except Exception as e:  # a bug in one seed should not hide the others' results
        run_dir = run_dir_for(spec, profile, variant, seed, results)
        msg = str(e) if isinstance(e, (DamagedFile, OSError)) or type(e).__module__.startswith("acbook") \
            else f"{type(e).__name__}: {e}"
        return RunResult(str(run_dir), "failed", error=msg)


def report_line(r: RunResult) -> str:
    tail = f"final eval {r.final_eval:.2f}" if r.final_eval is not None else (r.error or "")
    return f"{r.status:>11}  {r.run_dir}  {tail}"


def _report(r: RunResult) -> None:
    print(report_line(r), file=sys.stderr, flush=True)


def sweep(spec_file: SpecFile, profile: str = "smoke", *, jobs: int = 1, backend: str = "process",
          address: str | None = None, results: str | Path | None = None, variants: list[str] | None = None,
          seeds: list[int] | None = None, force: bool = False, learner: str | None = None,
          ray_init: dict | None = None, sets: dict | None = None) -> list[RunResult]:
    """Run every variant x seed. backend: "process" (`jobs` worker processes; jobs=1 runs in
    this process) or "ray" (tasks on `ray.init(address)`, or a local instance with `jobs` CPUs).
    Results come back in job order; after a stop signal, jobs never started come back with
    status `not started`. `sets`: the command line's --set overrides, applied to every variant
    (each then runs in a folder of its own, `spec.set_variant_name`)."""
    results = str(results if results is not None else results_dir())
    todo = sweep_jobs(spec_file, profile, variants, seeds, sets)
    broken: dict[int, RunResult] = {}
    for i, (variant, seed, spec) in enumerate(todo):   # refuse before anything runs
        run_dir = run_dir_for(spec, profile, variant, seed, results)
        try:
            check_run_dir(run_dir, spec, learner, force)
        except DamagedFile as e:     # this seed alone fails
            broken[i] = RunResult(str(run_dir), "failed", error=str(e))
    args = [(spec, seed, profile, variant, results, force, learner, list(sys.path), _record(spec_file, variant, sets))
            for variant, seed, spec in todo]
    keep = [i for i in range(len(args)) if i not in broken]
    for r in broken.values():
        _report(r)
    if backend == "process":
        done = _sweep_process([args[i] for i in keep], jobs)
    elif backend == "ray":
        from acbook.experiments.sweep.ray_backend import sweep_ray

        done = sweep_ray([args[i] for i in keep], jobs, address, ray_init or {}, _job, _report)
    else:
        raise ValueError(f"unknown backend {backend!r}; use process or ray")
    out: list[RunResult] = [broken.get(i) for i in range(len(args))]  # type: ignore[misc]
    for i, r in zip(keep, done):
        out[i] = r if r is not None else RunResult(str(run_dir_for(args[i][0], profile, args[i][3], args[i][1],
                                                                   results)), "not started")
    return out


def _sweep_process(args: list[tuple], jobs: int) -> list[RunResult | None]:
    if jobs <= 1:
        out: list[RunResult | None] = [None] * len(args)
        for i, a in enumerate(args):
            if signals.requested():
                break
            try:
                out[i] = _job(*a)
            except signals.Interrupted:
                out[i] = RunResult(str(run_dir_for(a[0], a[2], a[3], a[1], a[4])), "interrupted")
                _report(out[i])
                break
            _report(out[i])
        return out
    from acbook.experiments.sweep.workers import run_pool

    def dead(i: int, why: str) -> RunResult:
        spec, seed, profile, variant, results = args[i][:5]
        run_dir = run_dir_for(spec, profile, variant, seed, results)
        mark_dead(run_dir, why)
        return RunResult(str(run_dir), "failed", error=why)

    def done(i: int, r: RunResult) -> None:
        if not r.run_dir:
            spec, seed, profile, variant, results = args[i][:5]
            r.run_dir = str(run_dir_for(spec, profile, variant, seed, results))
        _report(r)

    return run_pool(_job, args, min(jobs, len(args)), done, dead)
