"""Shared test fixtures. pytest puts this folder on the import path (rootdir conftest), so test
modules import the helpers beside them (fake_learner, killing) without touching sys.path."""

import pytest

from acbook.experiments.spec import algos

FAKE = "fake_learner:FakeLearner"


@pytest.fixture
def register_fake(monkeypatch):
    """Register the deterministic fake learner (tests/fake_learner.py) as `actor_critic`."""
    import fake_learner

    entry = algos.ALGORITHMS["actor_critic"]
    monkeypatch.setitem(algos.ALGORITHMS, "actor_critic", algos.Algorithm(entry.section, FAKE))
    monkeypatch.setattr(fake_learner.FakeLearner, "nan_at", None)
    monkeypatch.setattr(fake_learner.FakeLearner, "sleep", 0.0)
    return fake_learner.FakeLearner
