"""Stale committed results: run dirs whose recorded spec hash or learner no longer matches
their spec, or whose files (the `render/` pictures included) no longer match their recorded checksums.

`acbook stale` lists them and `tests/test_results_fresh.py` fails on them. See specs/README.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from acbook.experiments.spec import BASELINE, SpecError, resolve, set_variant_name
from acbook.experiments.spec.catalog import load_all
from acbook.experiments.store import DamagedFile, _git, read_json, integrity
from acbook.experiments.store.layout import RunPath, seed_of


def _tracked_run_jsons(root: Path) -> list[Path] | None:
    out = _git(root, "ls-files", "-z", "--", "results")
    if out is None:
        return None
    return [root / p for p in out.split("\0") if p.endswith("/run.json")]


def run_json_files(root: str | Path = ".", tracked_only: bool | None = None) -> list[Path]:
    """run.json files under root/results/<id>/<profile>/<variant>/seed=<k>/.

    tracked_only: only files git tracks (default: yes when root is inside a git work tree).
    """
    root = Path(root)
    tracked = _tracked_run_jsons(root) if tracked_only in (None, True) else None
    if tracked_only and tracked is None:
        raise RuntimeError(f"{root} is not a git work tree")
    files = tracked if tracked is not None else sorted((root / "results").glob("*/*/*/*/run.json"))
    return [f for f in files if seed_of(f.parent.name) is not None and len(f.relative_to(root).parts) == 6]


def stale_results(root: str | Path = ".", tracked_only: bool | None = None,
                  skipped: list[tuple[str, str]] | None = None) -> list[tuple[str, str]]:
    """Committed result dirs that no longer match their spec: `[(run_dir, reason)]`.

    A dir is stale when no spec in root/specs/ has its id, the profile or variant is gone,
    its recorded spec hash differs from the current spec resolved for its profile/variant, it
    was made by another learner than the registered one, or its files changed after it finished.
    Two specs with one id are listed too (as the specs folder). A missing root is an error.
    Files in root/specs/ that are no valid spec are left out and added to ``skipped`` as (path, why).
    """
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root} is not a folder")
    specs: dict[str, Any]
    specs, stale = load_all(root / "specs", skipped)
    stale = [(str(Path(p).relative_to(root)) if Path(p).is_relative_to(root) else p, why) for p, why in stale]
    hashes: dict = {}
    for rj in run_json_files(root, tracked_only):
        run_dir = rj.parent
        run = RunPath.parse(run_dir)
        spec_id, profile, variant = run.spec, run.profile, run.variant
        rel = str(run_dir.relative_to(root))
        try:
            info = read_json(rj)
        except (OSError, DamagedFile) as e:
            stale.append((rel, f"unreadable run.json: {e}"))
            continue
        recorded = info.get("spec_hash")
        if spec_id not in specs:
            stale.append((rel, f"no spec with id {spec_id!r} in {root / 'specs'}"))
            continue
        key = (spec_id, profile, variant)
        if key not in hashes:
            try:
                hashes[key] = current_hash(info, specs[spec_id], profile, variant)
            except SpecError as e:
                hashes[key] = e
        current = hashes[key]
        if isinstance(current, SpecError):
            stale.append((rel, "; ".join(m for _, m in current.errors)))
        elif recorded != current:
            stale.append((rel, f"spec hash {str(recorded)[:8]} != current {current[:8]}"))
        elif why := _learner_or_damage(run_dir, info, specs[spec_id].algo.name):
            stale.append((rel, why))
    return stale


def _learner_or_damage(run_dir: Path, info: dict, algo: str) -> str | None:
    # run.json before format 2 named the learner by its module path and recorded no checksums
    if info.get("format", 1) >= 2 and info.get("learner") != algo:
        return f"made with learner {info.get('learner')!r}, not the registered {algo!r}"
    if info.get("status") != "finished":
        return None
    return integrity.damage(run_dir, info) or integrity.render_damage(run_dir, info)


def current_hash(info: dict, spec_file: Any, profile: str, variant: str) -> str:
    """The spec hash a run in the folder `variant` should record now: its profile and variant
    resolved, or for a run of the command line's --set (run.json's ``set``: the variant it was set
    on and the overrides), that variant with those overrides, in the folder they name. SpecError if
    neither resolves."""
    rec = info.get("set")
    if rec is None:
        return resolve(spec_file, profile, variant).content_hash()
    base, sets = (rec.get("variant", BASELINE), rec.get("overrides")) if isinstance(rec, dict) else (None, None)
    if not isinstance(base, str) or not isinstance(sets, dict) or not sets:
        raise SpecError([("set", f"run.json's set record is not a variant and its overrides: {rec!r}")])
    if (named := set_variant_name(base, sets)) != variant:
        raise SpecError([("set", f"run.json's --set overrides name the folder {named!r}, not {variant!r}")])
    return resolve(spec_file, profile, base, sets).content_hash()


def why_stale(info: dict, spec_file: Any, profile: str, variant: str) -> str | None:
    """Why a run (its run.json `info`) no longer matches `spec_file`'s profile/variant, or None."""
    try:
        want = current_hash(info, spec_file, profile, variant)
    except SpecError as e:
        return "; ".join(m for _, m in e.errors)
    if info.get("spec_hash") != want:
        return f"spec hash {str(info.get('spec_hash'))[:8]} != current {want[:8]}"
    if info.get("format", 1) >= 2 and info.get("learner") != spec_file.algo.name:
        return f"made with learner {info.get('learner')!r}, not the registered {spec_file.algo.name!r}"
    return None
