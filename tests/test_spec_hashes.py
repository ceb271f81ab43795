"""Every committed result's recorded spec hash is the hash its spec, profile and variant resolve to
now: the specs' configs can move between modules without changing any committed experiment."""

import json
import subprocess
from pathlib import Path

from acbook.experiments.spec import load_spec, resolve

ROOT = Path(__file__).resolve().parents[1]


def committed_runs() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-z", "--", "results"], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    return sorted(ROOT / p for p in out.split("\0") if p.endswith("/run.json"))


def test_every_committed_spec_hash_is_recomputed_exactly():
    runs = committed_runs()
    assert runs, "no committed results to compare with"
    specs, hashes, combos = {}, {}, set()
    for rj in runs:
        spec_id, profile, variant = rj.parent.relative_to(ROOT / "results").parts[:3]
        if spec_id not in specs:
            specs[spec_id] = load_spec(ROOT / "specs" / f"{spec_id}.yaml")
        key = (spec_id, profile, variant)
        if key not in hashes:
            hashes[key] = resolve(specs[spec_id], profile, variant).content_hash()
        recorded = json.loads(rj.read_text())["spec_hash"]
        assert recorded == hashes[key], f"{rj.parent.relative_to(ROOT)}: {recorded} != {hashes[key]}"
        combos.add(key)
    assert len(combos) >= 10   # every committed spec x profile x variant, not one of them
