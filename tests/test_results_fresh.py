"""Committed results must come from the current specs, so the book never shows stale curves."""

from pathlib import Path

from acbook.experiments.store.staleness import stale_results

ROOT = Path(__file__).parent.parent


def test_committed_results_match_their_specs():
    stale = stale_results(ROOT)
    assert not stale, (
        "committed results no longer match their spec; rerun them (acbook sweep SPEC --profile short) "
        "and commit, or remove them:\n" + "\n".join(f"  {d}: {why}" for d, why in stale))
