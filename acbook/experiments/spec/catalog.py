"""The specs of a project: every `specs/*.yaml`, by id. Two files may not share an id (both
would write to results/<id>/). See specs/README.md."""

from __future__ import annotations

from pathlib import Path

from acbook.experiments.spec import SpecError, SpecFile, load_spec, read_yaml


def ids_in(folder: str | Path, unreadable: list[tuple[str, str]] | None = None) -> dict[str, list[Path]]:
    """{id: [spec files declaring it]} for the YAML files in `folder`; those that cannot be read as
    YAML (binary, malformed, nested too deeply) are left out, and added to ``unreadable`` as
    (path, why) if given."""
    out: dict[str, list[Path]] = {}
    for path in sorted(Path(folder).glob("*.yaml")):
        try:
            data = read_yaml(path)
        except SpecError as e:
            if unreadable is not None:
                unreadable.append((str(path), "; ".join(msg for _, msg in e.errors)))
            continue
        if isinstance(data, dict) and isinstance(data.get("id"), str):
            out.setdefault(data["id"], []).append(path)
    return out


def duplicate_id_error(spec_file: SpecFile, folder: str | Path | None = None) -> SpecError | None:
    """A SpecError if another spec file in `folder` (default: the spec's own) has the same id."""
    src = Path(spec_file.source) if spec_file.source else None
    folder = Path(folder) if folder is not None else (src.parent if src else None)
    if folder is None:
        return None
    others = [p for p in ids_in(folder).get(spec_file.id, []) if src is None or p.resolve() != src.resolve()]
    if not others:
        return None
    return SpecError([("id", f"{spec_file.id!r} is also the id of {', '.join(map(str, others))}; "
                             "each spec needs its own id (it names results/<id>/)")], spec_file.source)


def load_all(folder: str | Path, skipped: list[tuple[str, str]] | None = None
             ) -> tuple[dict[str, SpecFile], list[tuple[str, str]]]:
    """({id: spec file} of the valid, uniquely named specs in `folder`, [(path, problem)]). Files
    that are no valid spec are left out (their own check is `acbook validate`), and added to
    ``skipped`` as (path, why) if given."""
    specs, problems = {}, []
    for spec_id, paths in ids_in(folder, skipped).items():
        if len(paths) > 1:
            problems.append((str(paths[0].parent), f"id {spec_id!r} is declared by {len(paths)} files: "
                                                   + ", ".join(p.name for p in paths)))
            continue
        try:
            specs[spec_id] = load_spec(paths[0])
        except SpecError as e:   # a broken spec fails its own check (acbook validate)
            if skipped is not None:
                skipped.append((str(paths[0]), "; ".join(f"{k}: {m}" if k else m for k, m in e.errors)))
    return specs, problems
