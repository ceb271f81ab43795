"""Stage 2 of the pipeline, run: one seed of a resolved spec trained, logged, evaluated,
checkpointed and resumed (`run_seed`). Its parts: `checkpoint` (the files a resume reads), `warm`
(a run that starts from another's weights), `signals` (SIGINT/SIGTERM as a clean stop) and `handoff`
(a checkpoint small enough to commit, so another machine resumes). See specs/README.md.

The learner contract (chapter 8; `acbook.learners.base` holds it as a Protocol):
`Learner(spec, seed)` with `env_steps`, `updates`, `update() -> dict[str, float]`,
`pop_episodes() -> list[dict]`, `evaluate(episodes, deterministic) -> list[float]`,
`state_dict()` (small state only: it must not deep-copy large buffers), `load_state_dict(d)`,
`close()`, and optionally `arrays() -> dict[str, torch.Tensor]`: large preallocated tensors that
the checkpoint saves each to its own file and restores in place (`acbook.experiments.run.checkpoint`),
and optionally a class attribute `LOGS` (names of extra CSVs) with `pop_logs() -> {name: [rows]}`,
whose rows go to `<name>.csv` in the run dir after each update.
`update()` raises FloatingPointError when a loss of that update is not finite.

A run's identity is its spec hash and its learner: the registered `algo.name` when the registry's
learner runs, the "module:Class" of an override. A finished seed's files are checked against the
checksums in its run.json before it is skipped. SIGINT/SIGTERM (`signals`) stop it at the next
update with a checkpoint, status `interrupted`.
"""

from __future__ import annotations

import os
import shutil
import signal
import statistics
import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from acbook import policy
from acbook.experiments.run import checkpoint, handoff, signals, warm
from acbook.experiments.spec import Spec
from acbook.experiments.spec.algos import ALGORITHMS, class_path, learner_class
from acbook.experiments.store import (CsvLog, DamagedFile, ResultsWriteError, atomic_write_text,
                                      clean_temp_files, device_info, now, provenance, read_json, write_json)
from acbook.experiments.store import integrity
from acbook.experiments.store.layout import RunPath
from acbook.paths import results_dir

CKPT = "ckpt/last.pt"
LOGS = ("episodes", "evals", "updates")


class RunConflict(Exception):
    """The run directory holds results of a different spec or learner, cannot be resumed
    exactly, or another process is running it."""


@dataclass
class RunResult:
    run_dir: str
    status: str                      # finished | failed | skipped | interrupted | busy
    error: str | None = None
    env_steps: int = 0
    updates: int = 0
    final_eval: float | None = None  # mean return of the last evaluation
    resumed_from: int | None = None  # update count of the checkpoint it resumed from
    nonfinite: bool = False          # failed on a non-finite loss: an unchanged rerun fails the same way


def run_path(spec: Spec, profile: str, variant: str, seed: int, results: str | Path | None = None) -> RunPath:
    """Where a seed of `spec` runs (default results root: the project's)."""
    return RunPath(spec.id, profile, variant, seed, Path(results if results is not None else results_dir()))


def run_dir_for(spec: Spec, profile: str, variant: str, seed: int, results: str | Path | None = None) -> Path:
    return run_path(spec, profile, variant, seed, results).dir


def learner_id(spec: Spec, learner: str | None = None) -> str:
    """The learner part of a run's identity: `algo.name` for the registry's class, else "module:Class"."""
    name = spec.algo.name
    if learner is None or (name in ALGORITHMS and learner == class_path(ALGORITHMS[name].learner)):
        return name
    return learner


def check_run_dir(run_dir: Path, spec: Spec, learner: str | None = None, force: bool = False,
                  approximate_resume: bool = False) -> str:
    """'new', 'finished', 'resume' or 'moved' (force: move the old dir aside first).

    Refuses (RunConflict) a dir of a different spec or learner and an EnvPool run that would have
    to resume, unless `approximate_resume` (then it resumes from fresh episodes and
    run.json records it); refuses (DamagedFile) an unreadable run.json and a finished seed whose
    files changed.
    """
    rj = run_dir / "run.json"
    if not run_dir.exists():
        return "new"
    if run_dir.exists() and not run_dir.is_dir():
        raise RunConflict(f"{run_dir} is a file, not a folder")
    if not rj.exists():
        return "new"
    try:
        info = read_json(rj)
    except DamagedFile as e:
        if force:
            return "moved"
        raise DamagedFile(f"{e}; rerun that seed with --force, which moves the old directory aside") from None
    why = _identity_mismatch(info, spec, learner_id(spec, learner))
    if why is None and info.get("status") == "finished":
        why = integrity.damage(run_dir, info)
        if why and not force:
            raise DamagedFile(f"{why}; rerun that seed with --force, which moves the old directory aside")
    elif why is None and not approximate_resume and not exact_resume(spec) and \
            ((run_dir / CKPT).exists() or handoff.exists(run_dir)):
        why = ("is an EnvPool run, which cannot resume exactly (EnvPool's env states cannot be saved); resume it "
               "from fresh episodes with `acbook run --approximate-resume` (recorded in run.json), or use "
               "env.backend: gymnasium with env.vectorization: sync; or start it over")
    if why:
        if not force:
            raise RunConflict(f"{run_dir} {why}; move it away or use --force (which moves it aside, never deletes it)")
        return "moved"
    return "finished" if info.get("status") == "finished" else "resume"


def exact_resume(spec: Spec) -> bool:
    """Whether a run of `spec` resumes bit-exactly: gymnasium's sync envs are pickled whole;
    EnvPool's keep only their normalization statistics (see specs/README.md)."""
    return spec.env.backend == "gymnasium"


def _identity_mismatch(info: dict, spec: Spec, learner: str) -> str | None:
    recorded = info.get("spec_hash")
    if recorded != spec.content_hash():
        return f"holds results of a different spec (hash {str(recorded)[:8]} != {spec.content_hash()[:8]})"
    if info.get("learner") != learner:
        return f"holds results of learner {info.get('learner')!r}, this run uses {learner!r}"
    return None


def _move_aside(run_dir: Path) -> Path:
    stamp = now().replace(":", "").replace("-", "").replace("+0000", "Z")
    dest = run_dir.with_name(f"{run_dir.name}.old-{stamp}")
    n = 1
    while dest.exists():
        dest = run_dir.with_name(f"{run_dir.name}.old-{stamp}-{n}")
        n += 1
    os.replace(run_dir, dest)
    return dest


class RunBusy(RunConflict):
    """Another process holds the seed's lock: it is running (or moving) that seed now."""


class Displaced(RunConflict):
    """The seed folder this process locked was moved or replaced under it: it writes nothing more."""


def lock_path(run_dir: Path) -> Path:
    """Where a seed's lock lives: ``<variant>/ckpt/<seed>.lock``, beside the seed folder, not in it,
    so that moving the folder aside (``--force``) leaves the lock where the next process looks."""
    return run_dir.parent / "ckpt" / f"{run_dir.name}.lock"


class _Lock:
    """An exclusive lock on a file (released by the OS even after kill -9); it names its holder's pid.

    ``create=False``: lock the file only if it is there (a folder's own ``ckpt/lock``, which
    acbook before the lock moved beside the folder used: held too, so such a process is seen)."""

    def __init__(self, path: Path, run_dir: Path | None = None, create: bool = True):
        self.path, self.create, self.fd = path, create, None
        self.run_dir = run_dir if run_dir is not None else path.parent.parent   # <seed>/ckpt/lock

    def __enter__(self):
        import fcntl

        try:
            if self.create:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            self.fd = os.open(self.path, os.O_RDWR | (os.O_CREAT if self.create else 0), 0o666)
        except FileNotFoundError:
            if self.create:
                raise ResultsWriteError(self.path, FileNotFoundError(f"no such folder: {self.path.parent}")) \
                    from None
            return self
        except OSError as e:
            raise ResultsWriteError(self.path, e) from None
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self.fd, 32, 0).decode(errors="replace").strip()
            os.close(self.fd)
            self.fd = None
            who = f"process {holder}" if holder.isdigit() else "another process"
            raise RunBusy(f"{self.run_dir} is busy: {who} is running it (its lock: {self.path})") from None
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"{os.getpid()}\n".encode(), 0)
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


class _Place:
    """The seed folder as this process made or found it under its lock (device and inode): `check()`
    before each write raises Displaced if another folder, or none, is at that path now."""

    def __init__(self, run_dir: Path):
        self.run_dir = run_dir
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise ResultsWriteError(run_dir, e) from None
        self.id = self._stat()

    def _stat(self):
        try:
            st = os.stat(self.run_dir)
        except OSError:
            return None
        return st.st_dev, st.st_ino

    def check(self) -> None:
        if self._stat() != self.id:
            raise Displaced(f"{self.run_dir} was moved or replaced while this process ran it (not by acbook, which "
                            "holds the seed's lock); it stopped and wrote nothing more there")


def _save_checkpoint(ckpt_dir: Path, learner: Any, state: dict, logs: dict[str, CsvLog], spec_hash: str,
                     place: _Place | None = None) -> None:
    if place is not None:
        place.check()
    for log in logs.values():
        log.sync()  # rows on disk before the checkpoint that counts them
    checkpoint.save(ckpt_dir, learner, {"spec_hash": spec_hash, "runner": dict(state),
                                        "rows": {k: len(v) for k, v in logs.items()},
                                        "env_steps": learner.env_steps, "updates": learner.updates})


def _mean_metrics(window: list[dict]) -> dict:
    keys = list(dict.fromkeys(k for m in window for k in m))
    return {k: statistics.fmean(m[k] for m in window if k in m) for k in keys}


def run_seed(spec: Spec, seed: int, *, profile: str, variant: str = "baseline",
             results: str | Path | None = None, force: bool = False, progress: bool | None = None,
             learner: str | None = None, threads: int | None = None, stop_at: int | None = None,
             approximate_resume: bool = False, overrides: dict | None = None) -> RunResult:
    """Train `spec` with `seed` into its run dir; resume from a checkpoint of the same spec.

    Skips a finished seed whose files match their checksums. A run dir of a different spec or
    learner, or a damaged one, is refused (force=True moves it aside to `seed=<k>.old-<time>`).
    A FloatingPointError from the learner ends the run with status failed, the last good
    checkpoint kept. `approximate_resume`: resume an EnvPool run from its checkpoint with
    fresh episodes (networks, optimizer, normalizer statistics and RNG restored; run.json records
    it). `learner` overrides the registry ("module:Class"). `threads`: torch threads
    (default ``train.threads``). `stop_at`: end the run as interrupted (checkpoint kept) after the
    first update that reaches this many env steps, before the budget (`acbook verify --max-steps`).
    Progress bar: default on when stderr is a terminal. `overrides`: what the command line's `--set`
    changed, ``{"variant": <the variant they were set on>, "overrides": {dotted key: value}}``,
    recorded in run.json as ``set`` (`variant` is then the folder `spec.set_variant_name` names).
    """
    run_dir = run_dir_for(spec, profile, variant, seed, results)
    with ExitStack() as held:   # one lock from the check to the end: the move aside and the run included
        try:
            held.enter_context(_Lock(lock_path(run_dir), run_dir))
        except ResultsWriteError:   # a read-only results root: a finished seed is still skipped
            if not (run_dir / "run.json").is_file() or check_run_dir(run_dir, spec, learner, False,
                                                                     approximate_resume) != "finished":
                raise
            return _skipped(run_dir)
        state = check_run_dir(run_dir, spec, learner, force, approximate_resume)
        if state == "finished":
            return _skipped(run_dir)
        if state == "moved":
            with _Lock(run_dir / "ckpt" / "lock", run_dir, create=False):   # an older acbook's run in it
                moved = _move_aside(run_dir)
            print(f"moved {run_dir} aside to {moved}", file=sys.stderr)
        place = _Place(run_dir)
        with _Lock(run_dir / "ckpt" / "lock", run_dir):   # seen by an older acbook too
            return _run_locked(spec, seed, profile, variant, run_dir, progress, learner, threads, stop_at,
                               approximate_resume, place, overrides)


def _skipped(run_dir: Path) -> RunResult:
    info = read_json(run_dir / "run.json")
    return RunResult(str(run_dir), "skipped", env_steps=info.get("env_steps", 0), updates=info.get("updates", 0),
                     final_eval=info.get("final_eval"))


def _run_locked(spec, seed, profile, variant, run_dir, progress, learner_path, threads, stop_at,
                approximate_resume, place: _Place, overrides: dict | None = None) -> RunResult:
    import torch

    prev_threads = torch.get_num_threads()
    torch.set_num_threads(threads or spec.train.threads)  # default 1: fastest for small nets; put back after
    try:
        return _run_in(spec, seed, profile, variant, run_dir, progress, learner_path, stop_at, approximate_resume,
                       place, overrides)
    finally:
        torch.set_num_threads(prev_threads)


def _run_in(spec, seed, profile, variant, run_dir, progress, learner_path, stop_at, approximate_resume,
            place: _Place, overrides: dict | None = None) -> RunResult:
    spec_hash = spec.content_hash()
    place.check()
    cls = learner_class(learner_path or spec.algo.name)
    ckpt_dir = run_dir / "ckpt"
    for folder in (run_dir, ckpt_dir):   # half-written temp files of a killed write
        clean_temp_files(folder)
    logs = {k: CsvLog(run_dir / f"{k}.csv") for k in LOGS + tuple(getattr(cls, "LOGS", ()))}
    rj_path = run_dir / "run.json"
    info = read_json(rj_path) if rj_path.exists() else {}
    ckpt, carried = _resume_point(run_dir, info, logs, spec_hash)
    _begin_attempt(info, spec, seed, profile, variant, learner_path, cls, ckpt, carried, overrides)
    atomic_write_text(run_dir / "spec.yaml", spec.to_yaml())

    def put(info: dict) -> None:   # run.json, only while the locked folder is still the one in place
        place.check()
        write_json(rj_path, info)

    put(info)

    lrn = None
    try:
        lrn = cls(spec, seed)
        state = _prepare(lrn, spec, seed, run_dir, ckpt, carried, logs, info, put, approximate_resume)
        result = _loop(lrn, spec, state, logs, ckpt_dir, spec_hash, progress,
                       desc=RunPath.parse(run_dir).name, stop_at=stop_at, place=place)
        result.resumed_from = ckpt["updates"] if ckpt is not None else None
        if result.status == "finished" and hasattr(lrn, "policy_state"):   # the trained policy on its own
            policy.save(run_dir / policy.FILE, lrn)
    except FloatingPointError as e:
        place.check()
        return _nonfinite(e, lrn, logs, info, put, run_dir)
    except BaseException as e:
        if not isinstance(e, Displaced):   # Displaced: the folder is another run's now; nothing written there
            _record_error(e, lrn, info, put)
        raise
    finally:
        if lrn is not None:
            lrn.close()
    _record_end(info, result, run_dir, lrn)
    put(info)
    result.run_dir = str(run_dir)
    return result


def _resume_point(run_dir: Path, info: dict, logs: dict[str, CsvLog], spec_hash: str) -> tuple[dict | None, bool]:
    """(the checkpoint the run goes on from, or None; whether it came by handoff): the local
    ``ckpt/last.pt``, else for an unfinished run the one carried here in git (`acbook handoff`)."""
    ckpt_dir = run_dir / "ckpt"
    ckpt = checkpoint.load(ckpt_dir)
    checkpoint.clean(ckpt_dir, ckpt)
    if ckpt is not None and ckpt.get("spec_hash") != spec_hash:  # run.json said same spec; the checkpoint disagrees
        raise RunConflict(f"{ckpt_dir / checkpoint.LAST} belongs to a different spec; rerun with --force")
    carried = ckpt is None and info.get("status") != "finished" and handoff.exists(run_dir)
    if carried:
        ckpt = handoff.load(run_dir, spec_hash, {k: len(v) for k, v in logs.items()})
    return ckpt, carried


def _begin_attempt(info: dict, spec: Spec, seed: int, profile: str, variant: str, learner_path: str | None,
                   cls: type, ckpt: dict | None, carried: bool, overrides: dict | None) -> None:
    """Update run.json's ``info`` for the attempt that starts now: identity, status running,
    provenance and CPU kernels, and (resuming) an entry in ``resumed``."""
    info.update({"format": integrity.FORMAT, "spec_id": spec.id, "profile": profile, "variant": variant,
                 "seed": seed, "spec_hash": spec.content_hash(), "learner": learner_id(spec, learner_path),
                 "learner_class": f"{cls.__module__}:{cls.__qualname__}", "status": "running", "error": None})
    if overrides:   # a run of the command line's --set: what was set (the spec hash covers the result)
        info["set"] = overrides
    if "kernels" not in info:   # the CPU kernels of each attempt (None: an attempt that did not record them)
        info["kernels"] = [None] if "started" in info else []
    info.setdefault("started", now())
    for k in ("ended", "checksums", "interrupted"):
        info.pop(k, None)
    info["provenance"] = provenance()  # of the latest attempt; each resume notes its commit
    if info["provenance"]["machine"]["kernels"] not in info["kernels"]:
        info["kernels"].append(info["provenance"]["machine"]["kernels"])
    if ckpt is not None:
        info.setdefault("resumed", []).append({"at": now(), "update": ckpt["updates"],
                                               "env_step": ckpt["env_steps"],
                                               "from": "handoff" if carried else "checkpoint",
                                               "exact": None if carried else exact_resume(spec),
                                               "git": info["provenance"]["git"],
                                               "kernels": info["provenance"]["machine"]["kernels"]})


def _prepare(lrn, spec: Spec, seed: int, run_dir: Path, ckpt: dict | None, carried: bool,
             logs: dict[str, CsvLog], info: dict, put, approximate_resume: bool) -> dict:
    """Bring a fresh learner and the logs to where the run stands (the checkpoint restored and the
    logs cut back to its rows; or empty logs and the warm start's parts); the runner's state."""
    info["provenance"]["machine"]["device"] = device_info(getattr(lrn, "device", "cpu"))
    put(info)
    if carried:
        info["resumed"][-1]["exact"] = handoff.restore(run_dir, ckpt, lrn, approximate_resume)
        put(info)
    elif ckpt is not None:
        checkpoint.restore(run_dir / "ckpt", ckpt, lrn)
    if ckpt is not None:
        for k, log in logs.items():
            log.truncate(ckpt["rows"][k])
        return ckpt["runner"]
    for log in logs.values():
        log.truncate(0)
    if spec.train.warm_start is not None:   # parts of another run's final state
        info["warm_start"] = warm.apply(lrn, spec, run_dir, seed)
        put(info)
    return {"next_eval": 0, "window": [], "last_return": None}


def _nonfinite(e: FloatingPointError, lrn, logs: dict[str, CsvLog], info: dict, put, run_dir: Path) -> RunResult:
    """A loss that was not finite: the rows so far synced, run.json failed, the last good checkpoint kept."""
    for log in logs.values():
        log.sync()
    steps, updates = getattr(lrn, "env_steps", 0), getattr(lrn, "updates", 0)
    info.update(status="failed", error=str(e), ended=now(), env_steps=steps, updates=updates)
    put(info)
    return RunResult(str(run_dir), "failed", error=str(e), env_steps=steps, updates=updates, nonfinite=True)


def _record_error(e: BaseException, lrn, info: dict, put) -> None:
    """run.json for a run stopped by ``e`` (interrupted, or failed naming it), as far as it can be written."""
    interrupted = isinstance(e, (KeyboardInterrupt, signals.Interrupted))
    info.update(status="interrupted" if interrupted else "failed", ended=now(),
                error=None if interrupted else f"{type(e).__name__}: {e}",
                env_steps=getattr(lrn, "env_steps", 0), updates=getattr(lrn, "updates", 0))
    try:
        put(info)
    except Exception:
        pass   # e.g. the disk is full, or the folder was moved away: the original error says so


def _record_end(info: dict, result: RunResult, run_dir: Path, lrn) -> None:
    """run.json's ``info`` for a run that ended by itself: finished (its files' checksums, the handoff
    removed) or stopped on request (the signal and the checkpoint's update)."""
    info.update(status=result.status, ended=now(), env_steps=result.env_steps, updates=result.updates,
                final_eval=result.final_eval)
    if result.status == "finished":
        handoff.remove(run_dir)   # a finished seed needs no resume
        info["checksums"] = integrity.checksums(run_dir)
    else:
        sig = signals.requested()
        info["interrupted"] = {"signal": signal.Signals(sig).name if sig else None, "checkpoint_update": lrn.updates}


def _loop(lrn, spec: Spec, state, logs, ckpt_dir, spec_hash, progress, desc, stop_at=None,
          place: _Place | None = None) -> RunResult:
    from tqdm import tqdm   # the plain bar: a notebook running a chapter needs no widget

    total = spec.train.total_steps
    if progress is None:
        progress = sys.stderr.isatty()
    bar = tqdm(total=total, initial=lrn.env_steps, unit="step", desc=desc, disable=not progress,
               dynamic_ncols=True, leave=False)
    t_window, steps_window = time.perf_counter(), lrn.env_steps
    last_eval = None

    def stopped() -> RunResult:
        _save_checkpoint(ckpt_dir, lrn, state, logs, spec_hash, place)
        return RunResult("", "interrupted", env_steps=lrn.env_steps, updates=lrn.updates)

    try:
        if signals.requested():
            return stopped()
        if lrn.env_steps == 0 and state["next_eval"] == 0:
            last_eval = _evaluate(lrn, spec, state, logs)
        while lrn.env_steps < total:
            if signals.requested():
                return stopped()
            before = lrn.env_steps
            metrics = lrn.update()
            if place is not None:
                place.check()   # before this update's rows are written
            _record_update(lrn, metrics, state, logs)
            done = lrn.env_steps >= total
            if lrn.updates % spec.train.log_every == 0 or done:
                dt = time.perf_counter() - t_window
                row = {"update": lrn.updates, "env_step": lrn.env_steps, **_mean_metrics(state["window"]),
                       "steps_per_s": (lrn.env_steps - steps_window) / dt if dt > 0 else float("nan")}
                logs["updates"].append([row])
                state["window"] = []
                t_window, steps_window = time.perf_counter(), lrn.env_steps
            if lrn.env_steps >= state["next_eval"] or done:
                last_eval = _evaluate(lrn, spec, state, logs)
            if lrn.updates % spec.train.checkpoint_every == 0 or done:
                _save_checkpoint(ckpt_dir, lrn, state, logs, spec_hash, place)
            bar.update(lrn.env_steps - before)
            if stop_at is not None and lrn.env_steps >= stop_at and not done:
                return stopped()   # a prefix of the run, as `acbook verify --max-steps` asks
            if state["last_return"] is not None:
                bar.set_postfix(ret=f"{state['last_return']:.1f}", refresh=False)
    finally:
        bar.close()
    if last_eval is None:  # resumed at the very end: the last eval row is on disk
        from acbook.experiments.store import read_csv

        rows = read_csv(logs["evals"].path)
        last_eval = rows[-1]["mean_return"] if rows else None
    return RunResult("", "finished", env_steps=lrn.env_steps, updates=lrn.updates, final_eval=last_eval)


def _evaluate(lrn, spec: Spec, state: dict, logs: dict[str, CsvLog]) -> float:
    """Evaluate now: one evals.csv row, the next evaluation scheduled; the mean return."""
    returns = [float(r) for r in lrn.evaluate(spec.eval.episodes, spec.eval.deterministic)]
    mean = statistics.fmean(returns)
    std = statistics.pstdev(returns) if len(returns) > 1 else 0.0
    logs["evals"].append([{"env_step": lrn.env_steps, "mean_return": mean, "std_return": std,
                           "returns": returns}])
    while state["next_eval"] <= lrn.env_steps:
        state["next_eval"] += spec.eval.every_steps
    return mean


def _record_update(lrn, metrics: dict, state: dict, logs: dict[str, CsvLog]) -> None:
    """An update's metrics into the logging window, the learner's own rows and the episodes that ended."""
    state["window"].append({k: float(v) for k, v in metrics.items()})
    for name, rows in (lrn.pop_logs() if hasattr(lrn, "pop_logs") else {}).items():
        logs[name].append(rows)   # a learner's own CSVs (its LOGS), e.g. SAC's probes
    episodes = lrn.pop_episodes()
    if episodes:
        logs["episodes"].append({"env_step": int(e["env_step"]), "return": float(e["return"]),
                                 "length": int(e["length"])} for e in episodes)
        state["last_return"] = float(episodes[-1]["return"])


def mark_dead(run_dir: Path, error: str) -> None:
    """Record in run.json that the process running this seed died (a sweep worker killed by the OS)."""
    rj = run_dir / "run.json"
    try:
        with _Lock(lock_path(run_dir), run_dir):
            info = read_json(rj)
            if info.get("status") == "running":
                info.update(status="failed", error=error, ended=now())
                write_json(rj, info)
    except (OSError, DamagedFile, RunConflict, ResultsWriteError):
        pass   # nothing recorded (or another process took the seed over): the summary still names it


def run_spec(path: str | Path, profile: str = "smoke", variant: str = "baseline",
             seeds: list[int] | None = None, **kwargs: Any) -> list[RunResult]:
    """Load, resolve and run a spec file's seeds (default: the profile's seeds), one after another."""
    from acbook.experiments.spec import load_spec, resolve

    spec = resolve(load_spec(path), profile, variant)
    return [run_seed(spec, s, profile=profile, variant=variant, **kwargs)
            for s in (spec.seeds if seeds is None else seeds)]


def remove_checkpoints(run_dir: str | Path) -> None:
    """Delete a run's ckpt/ (before committing `short` results)."""
    shutil.rmtree(Path(run_dir) / "ckpt", ignore_errors=True)
