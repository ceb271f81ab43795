"""Checkpoints that scale: small learner state in one file, large tensors each in its own file.

A learner's `state_dict()` holds only small state. A learner MAY also have
`arrays() -> dict[str, torch.Tensor]`: large preallocated tensors (a replay buffer's storage).
Each is written as its own `.npy` straight from the tensor's memory (no copy), into a fresh
`ckpt/arrays-<update>-<tag>/` folder; `ckpt/last.pt`, written last and atomically, names that
folder. A kill at any moment leaves `last.pt` naming a complete folder: the last good checkpoint.
On resume the arrays are read IN PLACE into the fresh learner's own tensors (`arrays()` of the
new learner), a chunk at a time, so memory holds one copy. See specs/README.md.

A checkpoint may come from a results folder someone sent, so nothing in it can run code: `load`
unpickles with ``torch.load(weights_only=True)`` and allows, beyond tensors and plain containers,
only what acbook's learners put there (`_safe_globals`); a sync env's snapshot inside it is
unpickled by `acbook.envs` with its own allowlist. Anything else is a DamagedFile naming the file.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import re
import secrets
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from acbook.experiments.store import DamagedFile, ResultsWriteError, atomic_write, file_mode

LAST = "last.pt"
CHUNK = 16 << 20   # bytes moved per read or write


def _arrays(learner: Any) -> dict:
    get = getattr(learner, "arrays", None)
    return dict(get()) if get is not None else {}


def _byte_view(t) -> memoryview:
    return memoryview(t.detach().numpy().reshape(-1)).cast("B")


def _write_array(path: Path, t) -> dict:
    if not t.is_contiguous():
        raise ValueError(f"arrays()[{path.stem!r}] must be a contiguous tensor")
    arr_dtype = np.dtype(str(t.dtype).removeprefix("torch."))
    header = {"descr": np.lib.format.dtype_to_descr(arr_dtype), "fortran_order": False, "shape": tuple(t.shape)}
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, file_mode())
    with os.fdopen(fd, "wb") as f:
        np.lib.format.write_array_header_2_0(f, header)
        if t.device.type == "cpu":
            view = _byte_view(t)
            for i in range(0, len(view), CHUNK):
                f.write(view[i:i + CHUNK])
        else:   # a GPU tensor goes through host memory one chunk of rows at a time
            flat = t.reshape(-1)
            step = max(1, CHUNK // t.element_size())
            for i in range(0, flat.numel(), step):
                f.write(_byte_view(flat[i:i + step].cpu()))
        f.flush()
        os.fsync(f.fileno())
    return {"file": path.name, "shape": list(t.shape), "dtype": str(t.dtype), "nbytes": t.numel() * t.element_size()}


def save(ckpt_dir: Path, learner: Any, extra: dict) -> None:
    """Write learner.state_dict() plus `extra` to ckpt_dir/last.pt, and arrays() beside it."""
    import torch

    arrays = _arrays(learner)
    manifest = None
    if arrays:
        name = f"arrays-{learner.updates:08d}-{secrets.token_hex(3)}"
        tmp = ckpt_dir / f".{name}.tmp"
        try:
            tmp.mkdir(parents=True)
            files = {k: _write_array(tmp / f"{k}.npy", t) for k, t in arrays.items()}
            os.replace(tmp, ckpt_dir / name)
            _fsync_dir(ckpt_dir)
        except OSError as e:
            shutil.rmtree(tmp, ignore_errors=True)
            raise ResultsWriteError(tmp, e) from None
        manifest = {"dir": name, "files": files}
    state = {**extra, "learner": learner.state_dict(), "arrays": manifest}
    atomic_write(ckpt_dir / LAST, lambda f: torch.save(state, f))
    for old in ckpt_dir.glob("arrays-*"):     # only now is the previous folder no longer needed
        if manifest is None or old.name != manifest["dir"]:
            shutil.rmtree(old, ignore_errors=True)


def _fsync_dir(d: Path) -> None:
    fd = os.open(d, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _safe_globals() -> list:
    """What acbook's checkpoints hold besides tensors and plain containers, and all that `load`
    unpickles: numpy arrays, scalars and dtypes (a learner's numpy state, gymnasium's statistics)
    and gymnasium's RunningMeanStd (the normalization of an EnvPool run)."""
    import numpy as np
    from gymnasium.wrappers.utils import RunningMeanStd

    try:
        from numpy._core.multiarray import _reconstruct, scalar
    except ImportError:   # numpy 1.x
        from numpy.core.multiarray import _reconstruct, scalar
    dtypes = [type(np.dtype(t)) for t in ("bool", "int8", "int16", "int32", "int64", "uint8", "uint16",
                                          "uint32", "uint64", "float16", "float32", "float64")]
    return [np.ndarray, np.dtype, _reconstruct, scalar, *dtypes, RunningMeanStd]


def load(ckpt_dir: Path) -> dict | None:
    """The small state of ckpt_dir/last.pt (None if there is none); DamagedFile if unreadable or
    if it names anything beyond `_safe_globals` (nothing in it is executed)."""
    import torch

    path = ckpt_dir / LAST
    if not path.exists():
        return None
    try:
        with torch.serialization.safe_globals(_safe_globals()):
            state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        refused = _refused(e)
        if refused is None:
            raise DamagedFile(f"{path} is a damaged checkpoint (UnpicklingError: {_first_sentence(e)}); "
                              "rerun that seed with --force, which moves the old directory aside") from None
        raise DamagedFile(f"{path} is not an acbook checkpoint: it names {refused}, which acbook never unpickles "
                          "(checkpoints hold tensors, numpy arrays and gymnasium's statistics); nothing in it was "
                          "run; rerun that seed with --force, which moves the old directory aside") from None
    except Exception as e:   # torch raises RuntimeError, EOFError, ...
        raise DamagedFile(f"{path} is a damaged checkpoint ({type(e).__name__}: {_first_sentence(e)}); "
                          "rerun that seed with --force, which moves the old directory aside") from None
    if not isinstance(state, dict) or "learner" not in state:
        raise DamagedFile(f"{path} is not an acbook checkpoint; rerun that seed with --force")
    return state


def _refused(e: pickle.UnpicklingError) -> str | None:
    """The global that ``torch.load(weights_only=True)`` refused, from its message (None: another error)."""
    m = re.search(r"GLOBAL ([\w.]+)", str(e)) or re.search(r"but got <class '([\w.]+)'>", str(e))
    return m.group(1) if m else None


@contextlib.contextmanager
def unpickling(path: Path):
    """A learner taking state from the checkpoint at ``path``: an env snapshot in it that is
    damaged, or names what acbook does not unpickle (`acbook.envs.UnsafeSnapshot`), becomes a
    DamagedFile naming ``path``."""
    try:
        yield
    except pickle.UnpicklingError as e:
        raise DamagedFile(f"{path}: {_first_sentence(e)}; nothing in it was run; rerun that seed with --force, "
                          "which moves the old directory aside") from None


def _first_sentence(e: BaseException) -> str:
    text = (str(e).splitlines() or [""])[0]
    return text.split(". ")[0].rstrip(".")


def restore(ckpt_dir: Path, state: dict, learner: Any) -> None:
    """Read the checkpoint's arrays into the fresh learner's tensors, then load its small state."""
    manifest = state.get("arrays")
    if manifest:
        dest = _arrays(learner)
        folder = ckpt_dir / manifest["dir"]
        for name, meta in manifest["files"].items():
            if name not in dest:
                raise DamagedFile(f"{folder / meta['file']}: the learner has no array {name!r} to restore into")
            _read_into(folder / meta["file"], dest[name], meta)
    with unpickling(ckpt_dir / LAST):
        learner.load_state_dict(state["learner"])


def _read_into(path: Path, t, meta: dict) -> None:
    import torch

    if list(t.shape) != meta["shape"] or str(t.dtype) != meta["dtype"] or not t.is_contiguous():
        raise DamagedFile(f"{path}: holds {meta['dtype']} {meta['shape']}, the learner's tensor is "
                          f"{t.dtype} {list(t.shape)}")
    try:
        f = open(path, "rb")
    except OSError as e:
        raise DamagedFile(f"{path} is missing from the checkpoint ({e.strerror})") from None
    with f:
        np.lib.format.read_magic(f)
        np.lib.format.read_array_header_2_0(f)
        if t.device.type == "cpu":
            view, done = _byte_view(t), 0
            while done < len(view):
                n = f.readinto(view[done:done + CHUNK])
                if not n:
                    break
                done += n
        else:
            flat, done = t.reshape(-1), 0
            step = max(1, CHUNK // t.element_size())
            for i in range(0, flat.numel(), step):
                buf = torch.empty(min(step, flat.numel() - i), dtype=t.dtype)
                n = f.readinto(_byte_view(buf))
                flat[i:i + buf.numel()].copy_(buf)
                done += n
        if done != meta["nbytes"]:
            raise DamagedFile(f"{path} is truncated ({done} of {meta['nbytes']} bytes); "
                              "rerun that seed with --force")


def clean(ckpt_dir: Path, state: dict | None) -> None:
    """Remove array folders that no checkpoint names (left by a kill between writes)."""
    keep = (state or {}).get("arrays") or {}
    for old in ckpt_dir.glob("arrays-*"):
        if old.name != keep.get("dir"):
            shutil.rmtree(old, ignore_errors=True)
