"""Stage 3 of the pipeline, store: the files a run leaves, written atomically, with run.json
provenance and CSV logs. Its parts: `layout` (the one `RunPath` of the results folders), `integrity`
(checksums of a finished seed), `staleness` (results that no longer match their spec or learner) and
`verify` (a committed seed re-run and compared).

A run directory `results/<spec-id>/<profile>/<variant>/seed=<k>/` (its path:
:mod:`acbook.experiments.store.layout`) holds `spec.yaml` (the resolved spec), `run.json` (status and
provenance), `episodes.csv`, `evals.csv`, `updates.csv`, `ckpt/` (checkpoints, never committed)
and, once `acbook render` drew the final policy, `render/` (see :mod:`acbook.render`). See
specs/README.md.
"""

from __future__ import annotations

import copy
import csv
import datetime as _dt
import errno
import functools
import io
import json
import os
import shutil
import platform
import subprocess
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Iterable

PACKAGES = ("torch", "numpy", "gymnasium", "mujoco", "pydantic")
TMP_SUFFIX = ".tmp"
# Paths whose changes make a run's code `dirty` (tracked edits and untracked files alike).
SOURCE_PATHS = ("acbook", "specs", "pyproject.toml", "constraints.txt")


class DamagedFile(Exception):
    """A result file that cannot be read or no longer matches its recorded checksum."""


class ResultsWriteError(Exception):
    """A result file could not be written: the message names the file and the cause."""

    def __init__(self, path: str | Path, cause: BaseException):
        self.path, self.cause = Path(path), cause
        super().__init__(f"cannot write {path}: {_write_cause(Path(path), cause)}")


def _write_cause(path: Path, e: BaseException) -> str:
    code = getattr(e, "errno", None)
    if code == errno.ENOSPC or _disk_full(path):
        return "the disk is full (no space left on device)"
    if code in (errno.EROFS, errno.EACCES, errno.EPERM):
        return f"the results folder is not writable ({os.strerror(code)})"
    dangling = next((d for d in (path, *path.parents) if d.is_symlink() and not d.exists()), None)
    if dangling is not None:
        return f"{dangling} is a symbolic link to {os.readlink(dangling)}, which does not exist"
    if code in (errno.ENOTDIR, errno.EEXIST) or (path.parent.exists() and not path.parent.is_dir()):
        return "a part of the results path is a file, not a folder"
    return getattr(e, "strerror", None) or f"{type(e).__name__}: {e}"


def _disk_full(path: Path) -> bool:
    for d in (path.parent, *path.parents):
        if d.is_dir():
            try:
                return shutil.disk_usage(d).free < 64 * 1024
            except OSError:
                return False
    return False


def file_mode() -> int:
    """0666 less the umask: what open() gives a new file (mkstemp alone would give 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


# ----------------------------------------------------------------------------------------
# Atomic writes: write a temp file in the same directory, fsync, then os.replace.

def atomic_write(path: str | Path, write: Callable[[Any], None], mode: str = "wb") -> None:
    """Call `write(f)` on a temp file next to `path`, then move it over `path` in one step.

    A reader (or a crash) sees either the old file or the new one, never half of one.
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TMP_SUFFIX)
        os.fchmod(fd, file_mode())
        with os.fdopen(fd, mode) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        if isinstance(e, (OSError, RuntimeError)) and not isinstance(e, ResultsWriteError):
            raise ResultsWriteError(path, e) from None   # e.g. torch's "unexpected pos" on a full disk
        raise


def clean_temp_files(folder: str | Path) -> list[Path]:
    """Remove the half-written temp files (`.NAME.*.tmp`) that a killed write left in `folder`."""
    gone = []
    for p in Path(folder).glob(f".*{TMP_SUFFIX}"):
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
        gone.append(p)
    return gone


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write(path, lambda f: f.write(text), mode="w")


def write_json(path: str | Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False, allow_nan=True) + "\n")


def read_json(path: str | Path) -> dict:
    """A JSON object from `path`; DamagedFile (naming the file) if it is not one."""
    try:
        obj = json.loads(Path(path).read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DamagedFile(f"{path} is damaged ({type(e).__name__}: {e})") from None
    if not isinstance(obj, dict):
        raise DamagedFile(f"{path} is damaged (expected a JSON object, got {type(obj).__name__})")
    return obj


def now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


# ----------------------------------------------------------------------------------------
# CSV logs

def _cell(v: Any) -> str:
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, float):
        return repr(v)          # shortest round-trip form: reading it back gives the same float
    if isinstance(v, (list, tuple)):
        return " ".join(_cell(x) for x in v)
    if v is None:
        return ""
    return str(v)


class CsvLog:
    """An append-only CSV whose rows can be cut back to the first n (on resume).

    Rows are dicts. The header is fixed by the first row; a later row with new columns
    rewrites the file (atomically) with the wider header, old rows left blank there.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.columns: list[str] = []
        self.rows = 0
        if self.path.exists():
            header, rows = _read_raw(self.path)
            self.columns, self.rows = header, len(rows)

    def __len__(self) -> int:
        return self.rows

    def append(self, rows: Iterable[dict]) -> None:
        rows = list(rows)
        if not rows:
            return
        new = [k for r in rows for k in r if k not in self.columns]
        if new:
            self._widen(list(dict.fromkeys(new)))
        with _open_append(self.path) as f:
            w = csv.writer(f)
            if self.rows == 0 and f.tell() == 0:
                w.writerow(self.columns)
            for r in rows:
                w.writerow([_cell(r.get(c)) for c in self.columns])
        self.rows += len(rows)

    def _widen(self, new: list[str]) -> None:
        old_rows = _read_raw(self.path)[1] if self.path.exists() else []
        self.columns = self.columns + new
        self._rewrite(old_rows)

    def _rewrite(self, rows: list[list[str]]) -> None:
        def write(f):
            w = csv.writer(f)
            w.writerow(self.columns)
            for r in rows:
                w.writerow(r + [""] * (len(self.columns) - len(r)))
        atomic_write(self.path, write, mode="w")

    def truncate(self, n: int) -> None:
        """Keep the header and the first `n` rows (also drops a half-written last line)."""
        if not self.path.exists():
            if n:
                raise ValueError(f"{self.path}: cannot keep {n} rows of a missing file")
            return
        header, rows = _read_raw(self.path)
        if len(rows) < n:
            raise ValueError(f"{self.path}: has {len(rows)} rows, the checkpoint expects {n}")
        self.columns = header
        self._rewrite(rows[:n])
        self.rows = n

    def sync(self) -> None:
        if self.path.exists():
            with _open_append(self.path) as f:
                os.fsync(f.fileno())


def _open_append(path: Path):
    try:
        return open(path, "a", newline="")
    except OSError as e:
        raise ResultsWriteError(path, e) from None


def _read_raw(path: Path) -> tuple[list[str], list[list[str]]]:
    try:
        text = path.read_text()
    except UnicodeDecodeError as e:
        raise DamagedFile(f"{path} is damaged (not UTF-8 text: {e})") from None
    if text and not text.endswith("\n"):          # a crash mid-line: drop the partial row
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        return [], []
    return rows[0], rows[1:]


def _parse(v: str) -> Any:
    if v == "":
        return None
    if " " in v:
        return [_parse(x) for x in v.split(" ")]
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v


def read_csv(path: str | Path) -> list[dict]:
    """Rows of a log written by CsvLog, numbers parsed (an `a b c` cell becomes a list)."""
    header, rows = _read_raw(Path(path))
    out = []
    for r in rows:
        d = {c: _parse(v) for c, v in zip(header, r)}
        if "returns" in d and not isinstance(d["returns"], (list, type(None))):
            d["returns"] = [d["returns"]]
        out.append(d)
    return out


# ----------------------------------------------------------------------------------------
# Provenance (run.json)

def _git(repo: Path, *args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.rstrip("\n") if out.returncode == 0 else None   # keep porcelain's leading " M"


def git_state(repo: Path) -> dict:
    """{"commit", "dirty", "changed"} of a checkout: dirty counts tracked edits and untracked files
    under SOURCE_PATHS (results being written do not make a run dirty)."""
    commit = (_git(repo, "rev-parse", "HEAD") or "").strip() or None
    status = _git(repo, "status", "--porcelain", "--untracked-files=all", "--", *SOURCE_PATHS) if commit else None
    changed = [line[3:] for line in status.splitlines()] if status else []
    return {"commit": commit, "dirty": bool(status) if status is not None else None, "changed": changed[:20]}


@functools.lru_cache(maxsize=None)
def _loaded_code_state(repo: Path) -> dict:
    """git_state of ``repo`` the first time this process asks: the code it runs was imported then,
    so a later edit or commit on disk does not change what a long-lived ``acbook run`` executes."""
    return git_state(repo)


def device_info(device) -> dict:
    """The device a run trained on: ``{"type": "cpu"}``, or ``{"type": "cuda", "name": ...}``."""
    import torch

    device = torch.device(device)
    if device.type == "cuda":
        return {"type": "cuda", "name": torch.cuda.get_device_name(device)}
    return {"type": device.type}


def provenance() -> dict:
    """What produced a run: acbook version, git commit and dirty flag (of the code this process
    loaded), package versions, machine (with the CPU kernels that decide its floats' last bits)."""
    import acbook
    from acbook.kernels import cpu_kernels

    repo = Path(acbook.__file__).resolve().parent.parent
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "acbook_version": acbook.__version__,
        "git": copy.deepcopy(_loaded_code_state(repo)),
        "packages": versions,
        "python": platform.python_version(),
        "machine": {"platform": platform.platform(), "processor": platform.machine(),
                    "cpu_count": os.cpu_count(), "kernels": cpu_kernels()},
    }
