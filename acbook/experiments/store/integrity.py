"""Checksums of a finished seed's files, recorded in its run.json and verified before use.

A finished seed is verified before it is skipped (`runner`), aggregated (`aggregate.load_runs`),
reported or verified (`acbook verify`): a file that changed after the seed finished is refused,
naming it. A seed's `render/` folder (`acbook render`, pictures made after it finished) is checked
on its own against the checksums in its `render.json`. See specs/README.md.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from acbook.experiments.store import DamagedFile, read_json
from acbook.experiments.store.layout import RunPath

RESULT_FILES = ("spec.yaml", "episodes.csv", "evals.csv", "updates.csv", "probes.csv", "policy.pt")   # acbook.policy.FILE
RENDER_DIR, RENDER_INFO = "render", "render.json"   # acbook.render's folder in a run dir
FORMAT = 2   # run.json format: 2 records `checksums` and the learner by its registered name


def sha256(path: str | Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def checksums(run_dir: str | Path) -> dict[str, str]:
    """{file name: sha256} of the result files that exist in `run_dir`."""
    run_dir = Path(run_dir)
    return {name: sha256(run_dir / name) for name in RESULT_FILES if (run_dir / name).is_file()}


def damage(run_dir: str | Path, info: dict) -> str | None:
    """Why a finished seed's files fail their recorded checksums, or None when they match.

    A run.json written before checksums existed (no `checksums` key) has nothing to check: None.
    """
    recorded = info.get("checksums")
    if recorded is None:
        return None
    run_dir = Path(run_dir)
    if not isinstance(recorded, dict):
        return f"{run_dir / 'run.json'}: 'checksums' is not a mapping"
    bad = _mismatch(run_dir, recorded)
    if bad is None:
        return None
    path, missing = bad
    return f"{path} is missing" if missing else f"{path} changed after the seed finished (sha256 differs from run.json)"


def _mismatch(folder: Path, recorded: dict) -> tuple[Path, bool] | None:
    """The first file of ``recorded`` ({name: sha256}) under ``folder`` that is missing (True)
    or whose content changed (False); None if all match."""
    for name, want in recorded.items():
        path = folder / name
        if not path.is_file():
            return path, True
        if sha256(path) != want:
            return path, False
    return None


def verify(run_dir: str | Path, info: dict) -> None:
    """Raise DamagedFile (naming the file and the way out) if a finished seed's files changed."""
    why = damage(run_dir, info)
    if why:
        raise DamagedFile(f"{why}; rerun that seed with --force, which moves the old directory aside")


def render_damage(run_dir: str | Path, info: dict) -> str | None:
    """Why a seed's ``render/`` no longer belongs to the run in ``info`` (its run.json), or None
    when there is none or it matches: render.json must name the run's spec hash and env steps, and
    the files it lists must match their recorded checksums."""
    run_dir = Path(run_dir)
    folder, again = run_dir / RENDER_DIR, render_command(run_dir)
    if not folder.exists():
        return None
    rj = folder / RENDER_INFO
    if not rj.is_file():
        return f"{rj} is missing; make it again with `{again}`"
    try:
        r = read_json(rj)
    except DamagedFile as e:
        return f"{e}; make it again with `{again}`"
    for key in ("spec_hash", "env_steps"):
        if r.get(key) != info.get(key):
            return (f"{rj} was made from another run ({key} {str(r.get(key))[:12]} != run.json's "
                    f"{str(info.get(key))[:12]}); make it again with `{again}`")
    files = r.get("files")
    if not isinstance(files, dict) or not files:
        return f"{rj}: 'files' lists no checksums; make it again with `{again}`"
    bad = _mismatch(folder, files)
    if bad is None:
        return None
    path, missing = bad
    if missing:
        return f"{path} is missing; make it again with `{again}`"
    return f"{path} changed after it was rendered (sha256 differs from {RENDER_INFO}); make it again with `{again}`"


def render_command(run_dir: str | Path, command: str = "render") -> str:
    """The `acbook` command line for the run in ``results/<id>/<profile>/<variant>/seed=<k>``."""
    run = RunPath.parse(run_dir)
    return f"acbook {command} specs/{run.spec}.yaml --profile {run.profile} --variant {run.variant} --seed {run.seed}"
