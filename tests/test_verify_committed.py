"""CI proves the committed curves real: one committed seed of each spec's cheapest committed profile
is re-run from scratch (`acbook verify`) and must be byte-identical to what is committed; of a
longer run, its first steps only (`--max-steps`): PREFIX env steps of an on-policy run, and of an
off-policy one its random steps plus OFF_POLICY_UPDATES gradient steps (a Humanoid SAC update costs
what about 25 Humanoid PPO env steps do). On other CPU kernels than the committed run's, bytes
cannot match: there `acbook verify` checks its first update to float rounding instead.

These re-runs are the slow tier (`make test-all`); `make test` keeps one canary, a short prefix of one
committed seed of the cheapest spec."""

import subprocess
import sys
from pathlib import Path

import pytest

from acbook.experiments.spec import load_spec, resolve
from acbook.experiments.store.staleness import run_json_files, stale_results

ROOT = Path(__file__).resolve().parents[1]
PREFIX = 100_000   # env steps re-run of a longer committed run (a Hopper PPO run: about 1.5 min)
OFF_POLICY_UPDATES = 5_000   # gradient steps after the random ones (Humanoid SAC: about 1 min)
CANARY = ("breakit-cartpole", "short", 5_000)   # spec, profile, env steps: a twentieth of one run, seconds


def prefix_steps(spec) -> int:
    """How many env steps of `spec`'s committed run the test re-runs."""
    if spec.algo.name == "sac":
        return spec.algo.learning_starts + int(OFF_POLICY_UPDATES / spec.algo.utd)
    return PREFIX


def cheapest_committed() -> list[tuple[Path, str]]:
    """(spec file, profile) per spec id with committed results: the profile with the fewest steps."""
    profiles: dict[str, set[str]] = {}
    for rj in run_json_files(ROOT, tracked_only=None):
        spec_id, profile = rj.parts[-5], rj.parts[-4]
        profiles.setdefault(spec_id, set()).add(profile)
    out = []
    for path in sorted((ROOT / "specs").glob("*.yaml")):
        sf = load_spec(path)
        if sf.id in profiles:
            known = [p for p in profiles[sf.id] if p in sf.profiles]
            out.append((path, min(known, key=lambda p: resolve(sf, p).train.total_steps)))
    return out


def assert_reruns_identical(spec_path: Path, profile: str, max_steps: int | None) -> None:
    """`acbook verify --sample 1` on `spec_path`'s committed `profile` results (its first `max_steps`
    env steps where that is shorter than the run) reports the seed identical, or equal to rounding."""
    sf = load_spec(spec_path)
    prefix = f"results/{sf.id}/{profile}/"
    stale = [d for d, _ in stale_results(ROOT) if d.startswith(prefix)]
    if stale:   # test_results_fresh fails for these; a stale seed cannot be re-run as committed
        pytest.skip(f"{len(stale)} committed seeds under {prefix} are stale; rerun them first")
    ws = resolve(sf, profile).train.warm_start
    if ws is not None and not any((ROOT / "results" / ws.spec / ws.profile / ws.variant).glob("seed=*/ckpt/last.pt")):
        pytest.skip(f"{sf.id} starts from {ws.spec}/{ws.profile} runs whose checkpoints are not on disk "
                    "(they stay out of git); that spec's own results are verified")
    spec = resolve(sf, profile)
    steps = ["--max-steps", str(max_steps)] if max_steps is not None and spec.train.total_steps > max_steps else []
    out = subprocess.run([sys.executable, "-m", "acbook", "verify", str(spec_path), "--profile", profile,
                          "--sample", "1", "--results", str(ROOT / "results"), *steps],
                         capture_output=True, text=True, timeout=1800)   # generous: a busy 2-core machine runs two of these at once
    assert out.returncode == 0, out.stdout + out.stderr
    # byte for byte on the committed run's CPU kernels; elsewhere the same up to float rounding
    assert ("1 of 1 re-run seeds identical to the committed results" in out.stdout
            or "0 of 1 re-run seeds identical to the committed results, 1 the same up to float rounding"
            in out.stdout), out.stdout


@pytest.mark.slow
@pytest.mark.parametrize("spec_path, profile", cheapest_committed(), ids=lambda x: getattr(x, "stem", x))
def test_one_committed_seed_reruns_byte_identical(spec_path, profile):
    assert_reruns_identical(spec_path, profile, prefix_steps(resolve(load_spec(spec_path), profile)))


def test_canary_a_prefix_of_one_committed_seed_reruns_identical():
    spec_id, profile, steps = CANARY
    assert_reruns_identical(ROOT / "specs" / f"{spec_id}.yaml", profile, steps)
