"""Warm starts (``train.warm_start``): a run that begins from parts of another run's final state.

The source is the run of spec ``warm_start.spec`` at ``warm_start.profile`` / ``warm_start.variant``
with the same seed, in the same results root; it must be finished and intact, and its final checkpoint (``ckpt/last.pt``, kept after a
run ends) gives the parts named in ``keep``, and the learner's ``warm_start(state, keep)`` copies
them into its fresh self. run.json records which run and checkpoint it came from. Chapter 10's
"Deadly Critic Lag" keeps a trained critic under a fresh actor this way. See specs/README.md.
"""

from __future__ import annotations

from pathlib import Path

import acbook.experiments.run.checkpoint as checkpoint

from acbook.experiments.store import DamagedFile, read_json, integrity
from acbook.experiments.store.layout import RunPath

__all__ = ["source_dir", "apply"]


class WarmStartError(RuntimeError):
    """The source of a warm start is missing, unfinished or of another spec."""


def source_dir(run_dir: Path, spec, seed: int) -> Path:
    """<results>/<spec>/<profile>/<variant>/seed=<seed> of ``warm_start``, in ``run_dir``'s results root.

    WarmStartError if it does not resolve (symbolic links followed) inside that results root:
    checked before anything there is opened."""
    ws, root = spec.train.warm_start, RunPath.parse(run_dir).root
    src = RunPath(ws.spec, ws.profile, ws.variant, seed, root).dir
    if not src.resolve().is_relative_to(root.resolve()):
        raise WarmStartError(f"train.warm_start: {src} resolves to {src.resolve()}, outside the results root "
                             f"{root.resolve()}; a warm start reads only runs of its own results root")
    return src


def apply(learner, spec, run_dir: Path, seed: int) -> dict:
    """Copy ``keep`` from the source run's final checkpoint into ``learner``; the provenance."""
    if not hasattr(learner, "warm_start"):   # before any file of the source is opened
        raise WarmStartError(f"train.warm_start: algo {spec.algo.name!r} has no warm start")
    ws, src = spec.train.warm_start, source_dir(run_dir, spec, seed)
    hint = (f"run `acbook run specs/{ws.spec}.yaml --profile {ws.profile} --variant {ws.variant} "
            f"--seed {seed}` first")
    if not (src / "run.json").is_file():
        raise WarmStartError(f"train.warm_start: no run at {src}; {hint}")
    info = read_json(src / "run.json")
    if info.get("status") != "finished":
        raise WarmStartError(f"train.warm_start: {src} is {info.get('status')}, not finished; {hint}")
    integrity.verify(src, info)
    state = checkpoint.load(src / "ckpt")
    if state is None:
        raise WarmStartError(f"train.warm_start: {src / 'ckpt' / checkpoint.LAST} is missing "
                             f"(checkpoints stay out of git); {hint} to rebuild it")
    if state.get("env_steps") != info.get("env_steps"):
        raise DamagedFile(f"{src / 'ckpt' / checkpoint.LAST} is not the run's final checkpoint")
    with checkpoint.unpickling(src / "ckpt" / checkpoint.LAST):
        learner.warm_start(state["learner"], list(ws.keep))
    return {"run": RunPath.parse(src).name, "spec_hash": info["spec_hash"],
            "env_steps": info["env_steps"], "checkpoint_sha256": integrity.sha256(src / "ckpt" / checkpoint.LAST),
            "keep": list(ws.keep)}
