"""A run's checkpoint in a form git can carry to another machine: `acbook handoff`. See specs/README.md.

A long run outlives the machine it started on only if what its resume needs travels with the
results. `ckpt/` is local (and a replay buffer's storage is far too large for git), so
:func:`write` makes `<run dir>/handoff/` from the latest local checkpoint:

- ``last.pt``: the checkpoint's small state (networks, optimizers, normalizer statistics, RNG,
  counters), with the training env's pickled snapshot left out;
- ``actions-<start>-<stop>.npy`` (learners with a replay buffer): the actions the run took,
  steps ``[start, stop)``, one file per handoff, each written once;
- ``handoff.json``, written last: the update, the spec hash, the CSV row counts, a SHA-256 of each
  actions file and of the replay buffer's storage.

On a machine with no local checkpoint the runner resumes from it (:func:`load`, :func:`restore`):
a learner with a buffer gets a fresh env and *replays* the recorded actions, which rebuilds both
the buffer and the env's state; the rebuild is exact when the buffer's digest and the current
observation match the recorded ones (the same MuJoCo build steps the same way), and is refused
otherwise unless `--approximate-resume`. An EnvPool run resumes from fresh episodes, as
from its local checkpoint. A finished seed's handoff folder is deleted.
"""

from __future__ import annotations

import hashlib
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

import acbook.experiments.run.checkpoint as checkpoint
from acbook.experiments.store import DamagedFile, atomic_write, now, read_json, write_json

DIR, INFO = "handoff", "handoff.json"
_REPLAYED = {"kind": "replayed"}   # the env snapshot of a handoff: rebuilt by replaying the actions


class HandoffError(Exception):
    """A handoff that cannot be written or does not match the run it should resume."""


def folder(run_dir: Path) -> Path:
    return Path(run_dir) / DIR


def exists(run_dir: Path) -> bool:
    return (folder(run_dir) / INFO).is_file()


def remove(run_dir: Path) -> None:
    shutil.rmtree(folder(run_dir), ignore_errors=True)


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(memoryview(np.ascontiguousarray(a)).cast("B")).hexdigest()


def _buffer_digests(arrays: dict[str, np.ndarray]) -> dict[str, str]:
    return {k: _digest(v) for k, v in sorted(arrays.items()) if k.startswith("buffer.") and k != "buffer.actions"}


def _local_checkpoint(ckpt_dir: Path, tries: int = 5) -> tuple[dict, dict[str, np.ndarray]]:
    """The latest checkpoint's state and its arrays (memory-mapped), read while the run may go on."""
    for _ in range(tries):
        state = checkpoint.load(ckpt_dir)
        if state is None:
            raise HandoffError(f"{ckpt_dir / checkpoint.LAST}: no checkpoint to hand off")
        manifest = state.get("arrays")
        try:
            arrays = {k: np.load(ckpt_dir / manifest["dir"] / m["file"], mmap_mode="r")
                      for k, m in manifest["files"].items()} if manifest else {}
            return state, arrays
        except FileNotFoundError:   # the run wrote a newer checkpoint meanwhile: read that one
            time.sleep(1.0)
    raise HandoffError(f"{ckpt_dir}: the checkpoint kept changing while it was read; try again")


def write(run_dir: Path) -> dict:
    """Write `run_dir/handoff/` from the run's latest local checkpoint; returns its handoff.json."""
    run_dir = Path(run_dir)
    state, arrays = _local_checkpoint(run_dir / "ckpt")
    learner = state["learner"]
    env = learner.get("loop", {}).get("env", {})
    out = folder(run_dir)
    out.mkdir(exist_ok=True)
    parts: list[dict] = []
    if env.get("kind") == "pickle":   # sync gymnasium envs: rebuilt by replaying the buffer's actions
        if "buffer.actions" not in arrays:
            raise HandoffError(f"{run_dir}: a run on gymnasium's sync envs hands off only with a replay buffer "
                               "(its env is rebuilt by replaying the buffer's actions); this one has none")
        buf = learner["buffer"]
        steps = int(buf["steps"])
        if steps >= int(buf["slots"]):
            raise HandoffError(f"{run_dir}: the replay buffer has wrapped around ({steps} steps in {buf['slots']} "
                               "slots), so it no longer holds every action the run took")
        parts = _write_actions(out, arrays["buffer.actions"][:steps])
        learner = {**learner, "loop": {**learner["loop"], "env": _REPLAYED}}
    elif env.get("kind") != "stats":
        raise HandoffError(f"{run_dir}: unknown env snapshot kind {env.get('kind')!r}")
    small = {k: v for k, v in state.items() if k not in ("learner", "arrays")}
    atomic_write(out / checkpoint.LAST, lambda f: _torch_save({**small, "learner": learner, "arrays": None}, f))
    info = {"spec_hash": state["spec_hash"], "updates": state["updates"], "env_steps": state["env_steps"],
            "rows": state["rows"], "written": now(), "actions": parts,
            "buffer_sha256": _buffer_digests(arrays), "last_pt_sha256": _file_digest(out / checkpoint.LAST)}
    write_json(out / INFO, info)
    return info


def _torch_save(obj: Any, f) -> None:
    import torch

    torch.save(obj, f)


def _file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(1 << 20):
            h.update(block)
    return h.hexdigest()


def _write_actions(out: Path, actions: np.ndarray) -> list[dict]:
    """Files covering actions[0:T]: those already there are kept (checked), one new file for the rest."""
    parts, start = [], 0
    old = read_json(out / INFO).get("actions", []) if (out / INFO).is_file() else []
    for p in old:
        a, b = int(p["start"]), int(p["stop"])
        path = out / p["file"]
        if a != start or b > len(actions) or not path.is_file() or \
                _digest(np.load(path, mmap_mode="r")) != p["sha256"] or p["sha256"] != _digest(actions[a:b]):
            break   # another run's actions, or a damaged file: write the rest again from here
        parts.append(p)
        start = b
    keep = {p["file"] for p in parts}
    for stale in out.glob("actions-*.npy"):
        if stale.name not in keep:
            stale.unlink()
    if start < len(actions):
        name = f"actions-{start:08d}-{len(actions):08d}.npy"
        chunk = np.ascontiguousarray(actions[start:])
        atomic_write(out / name, lambda f: np.save(f, chunk, allow_pickle=False))
        parts.append({"file": name, "start": start, "stop": len(actions), "sha256": _digest(chunk)})
    return parts


def load(run_dir: Path, spec_hash: str, rows: dict[str, int]) -> dict:
    """The handoff's checkpoint state, after checking it against the run: its spec hash and the
    CSV rows it counts (`rows`: the rows on disk now)."""
    out = folder(run_dir)
    info = read_json(out / INFO)
    if info.get("spec_hash") != spec_hash:
        raise HandoffError(f"{out / INFO} belongs to spec hash {str(info.get('spec_hash'))[:8]}, "
                           f"the run is {spec_hash[:8]}; rerun with --force")
    if _file_digest(out / checkpoint.LAST) != info.get("last_pt_sha256"):
        raise DamagedFile(f"{out / checkpoint.LAST} does not match the digest in {out / INFO}")
    state = checkpoint.load(out)
    if state.get("updates") != info.get("updates") or state.get("spec_hash") != spec_hash:
        raise HandoffError(f"{out / checkpoint.LAST} is at update {state.get('updates')}, {out / INFO} "
                           f"says {info.get('updates')}")
    short = {k: (n, rows.get(k, 0)) for k, n in state["rows"].items() if rows.get(k, 0) < n}
    if short:
        what = ", ".join(f"{k}.csv has {have} rows, the handoff counts {n}" for k, (n, have) in short.items())
        raise HandoffError(f"{out} is at update {state['updates']}, but {what}: the CSVs and the handoff "
                           "come from different points of the run")
    state["handoff"] = info
    return state


def restore(run_dir: Path, state: dict, learner: Any, approximate: bool) -> bool:
    """Put a handoff's state into a fresh learner; True when the resume is exact (see module)."""
    info, small = state["handoff"], state["learner"]
    if small["loop"]["env"] != _REPLAYED:
        with checkpoint.unpickling(folder(run_dir) / checkpoint.LAST):
            learner.load_state_dict(small)
        return False
    out = folder(run_dir)
    actions = [np.load(out / p["file"], mmap_mode="r") for p in info["actions"]]
    for p, a in zip(info["actions"], actions):
        if _digest(a) != p["sha256"]:
            raise DamagedFile(f"{out / p['file']} does not match its digest in {out / INFO}")
    import torch

    learner.replay(torch.from_numpy(np.concatenate(actions)) if actions else None)
    rebuilt = _buffer_digests({k: v.numpy() for k, v in learner.arrays().items()})
    same_obs = torch.equal(learner.loop.obs.cpu(), small["loop"]["obs"].cpu())
    differ = sorted(k for k in info["buffer_sha256"] if rebuilt.get(k) != info["buffer_sha256"][k])
    if (differ or not same_obs) and not approximate:
        raise HandoffError(f"{out}: replaying the recorded actions did not rebuild the run exactly "
                           f"({', '.join(differ) or 'the current observation'} differ: another MuJoCo build or "
                           "CPU?); resume it anyway with `acbook run --approximate-resume`")
    loop = {**small["loop"], "obs": learner.loop.obs, "prev_done": learner.loop.prev_done}
    with checkpoint.unpickling(out / checkpoint.LAST):
        learner.load_state_dict({**small, "loop": loop})
    return not differ and same_obs
