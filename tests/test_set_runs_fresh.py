"""A run of the command line's `--set` is a variant of its own (`spec.set_variant_name`'s folder,
run.json's `set`): `acbook stale` and the report's staleness check resolve it from the spec and
its recorded overrides, so it is current until the spec changes, not stale for its folder name."""

import json

from acbook.book.report import stale_runs
from acbook.experiments.run import run_seed
from acbook.experiments.spec import load_spec, resolve, set_variant_name
from acbook.experiments.store.staleness import stale_results, why_stale

from test_runner import SPEC, write_spec

SETS = {"algo.critic_lr": 0.002}


def _set_run(root, variant, sets=SETS):
    """What `acbook run --variant <variant> --set ...` does (cli._set_variant, then run_seed)."""
    sf = load_spec(root / "specs" / "fake-test.yaml")
    folder = set_variant_name(variant, sets)
    r = run_seed(resolve(sf, "smoke", variant, sets), 0, profile="smoke", variant=folder,
                 results=root / "results", overrides={"variant": variant, "overrides": sets})
    assert r.status == "finished"
    return folder


def test_a_set_run_is_current_and_goes_stale_when_its_spec_changes(tmp_path, register_fake):
    write_spec(tmp_path)
    folders = [_set_run(tmp_path, v) for v in ("baseline", "fast")]
    sf = load_spec(tmp_path / "specs" / "fake-test.yaml")
    for folder, v in zip(folders, ("baseline", "fast")):   # the overrides change the hash: a variant of its own
        info = json.loads((tmp_path / "results" / "fake-test" / "smoke" / folder / "seed=0" / "run.json").read_text())
        assert info["spec_hash"] != resolve(sf, "smoke", v).content_hash()
    assert stale_results(tmp_path, tracked_only=False) == []
    assert stale_runs(sf, "smoke", tmp_path / "results") == []

    write_spec(tmp_path, dict(SPEC, profiles=dict(SPEC["profiles"], smoke={"train.total_steps": 400})))
    stale = stale_results(tmp_path, tracked_only=False)
    assert sorted(p for p, _ in stale) == sorted(f"results/fake-test/smoke/{f}/seed=0" for f in folders)
    assert all("spec hash" in why and "!= current" in why for _, why in stale)


def test_a_set_record_that_does_not_name_its_folder_is_stale(tmp_path, register_fake):
    write_spec(tmp_path)
    folder = _set_run(tmp_path, "baseline")
    sf = load_spec(tmp_path / "specs" / "fake-test.yaml")
    info = json.loads((tmp_path / "results" / "fake-test" / "smoke" / folder / "seed=0" / "run.json").read_text())
    assert why_stale(info, sf, "smoke", folder) is None
    other = dict(info, set={"variant": "baseline", "overrides": {"algo.critic_lr": 0.004}})
    assert why_stale(other, sf, "smoke", folder) == (
        f"run.json's --set overrides name the folder {set_variant_name('baseline', other['set']['overrides'])!r}, "
        f"not {folder!r}")
    assert "not a variant and its overrides" in why_stale(dict(info, set={"variant": "baseline"}), sf, "smoke", folder)
    assert "unknown variant" in why_stale({k: v for k, v in info.items() if k != "set"}, sf, "smoke", folder)
