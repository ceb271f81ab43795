"""acbook.experiments.stats: IQM, stratified bootstrap, probability of improvement, learning curves,
wall-clock times.

Expected values are worked by hand or by a plain loop written here.
"""

import itertools

import numpy as np
import pytest

from acbook.experiments.stats import (
                                      iqm,
                                      iqm_ci,
                                      learning_curves,
                                      plot_curves,
                                      probability_of_improvement,
                                      probability_of_improvement_ci,
                                      stratified_bootstrap,
                                      wall_clock,
                                      )


@pytest.mark.parametrize("scores, expected", [
    ([1, 2, 3, 4], 2.5),                 # n=4: cut 1 each end, mean(2, 3)
    ([1, 2, 3, 4, 100], 3.0),            # n=5: cut 1 each end, mean(2, 3, 4): the outlier is gone
    (list(range(8)), 3.5),               # n=8: cut 2 each end, mean(2, 3, 4, 5)
    ([5, 5, 5], 5.0),                    # n=3: nothing cut
])
def test_iqm_by_hand(scores, expected):
    assert iqm(np.array(scores)) == pytest.approx(expected)


def test_iqm_pools_runs_and_tasks():
    scores = np.array([[0, 10], [1, 11], [2, 12], [3, 13]])   # 8 scores: cut 2 each end -> mean(2, 3, 10, 11)
    assert iqm(scores) == pytest.approx(6.5)


def test_probability_of_improvement_matches_a_pair_count():
    rng = np.random.default_rng(1)
    x, y = rng.integers(0, 5, 6).astype(float), rng.integers(0, 5, 4).astype(float)
    count = sum(1.0 if a > b else 0.5 if a == b else 0.0 for a, b in itertools.product(x, y))
    assert probability_of_improvement(x, y) == pytest.approx(count / (len(x) * len(y)))
    assert probability_of_improvement([3, 4], [1, 2]) == 1.0
    assert probability_of_improvement([1, 2], [1, 2]) == 0.5


def test_probability_of_improvement_ci():
    p, lo, hi = probability_of_improvement_ci([10, 11, 12], [1, 2, 3])
    assert (p, lo, hi) == (1.0, 1.0, 1.0)          # every resample of x beats every resample of y
    p, lo, hi = probability_of_improvement_ci([1, 5, 9, 2], [3, 4, 6, 8], reps=500)
    assert lo <= p <= hi and 0 <= lo and hi <= 1 and hi > lo


def test_iqm_ci_brackets_the_point():
    x = np.array([1.0, 3.0, 2.0, 8.0, 5.0, 4.0])
    p, lo, hi = iqm_ci(x, reps=500)
    assert p == pytest.approx(iqm(x)) and lo <= p <= hi and x.min() <= lo and hi <= x.max()
    assert iqm_ci(np.full(5, 2.0)) == (2.0, 2.0, 2.0)


def test_bootstrap_is_stratified_by_task():
    # Runs are resampled within each task: every resample keeps three scores of each task, so
    # the pooled mean is always 50. A bootstrap that pooled tasks first would spread.
    scores = np.array([[0.0, 100.0]] * 3)
    assert stratified_bootstrap(scores, np.mean, reps=300) == (50.0, 50.0, 50.0)


def test_learning_curves_on_a_common_grid():
    seeds = {  # two seeds evaluated at different steps, both linear
        0: {"evals": [{"env_step": 0, "mean_return": 0.0}, {"env_step": 100, "mean_return": 10.0}]},
        1: {"evals": [{"env_step": 0, "mean_return": 0.0}, {"env_step": 40, "mean_return": 8.0},
                      {"env_step": 80, "mean_return": 16.0}]},
    }
    c = learning_curves(seeds, points=5, stat="mean", reps=100)
    np.testing.assert_allclose(c["steps"], [0, 20, 40, 60, 80])       # up to the step both reached
    np.testing.assert_allclose(c["per_seed"], [[0, 2, 4, 6, 8], [0, 4, 8, 12, 16]])
    np.testing.assert_allclose(c["point"], [0, 3, 6, 9, 12])
    assert np.all(c["lo"] <= c["point"] + 1e-12) and np.all(c["point"] <= c["hi"] + 1e-12)
    assert c["seeds"] == [0, 1]


def test_plot_curves():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seeds = {s: {"evals": [{"env_step": 0, "mean_return": s}, {"env_step": 10, "mean_return": 2.0 * s}]}
             for s in range(3)}
    fig, ax = plt.subplots()
    plot_curves(ax, {"baseline": learning_curves(seeds, points=4, reps=50)})
    assert len(ax.lines) == 1 and len(ax.collections) == 1 and ax.get_legend() is not None
    plt.close(fig)


def toy_seed(seed, rates, evals):
    """A seed logged every 100 env steps at the given steps_per_s, evaluated at (env_step, return)."""
    return {"run": {"spec_id": "toy", "profile": "short", "variant": "baseline", "seed": seed},
            "updates": [{"update": i + 1, "env_step": 100 * (i + 1), "steps_per_s": r} for i, r in enumerate(rates)],
            "evals": [{"env_step": s, "mean_return": y} for s, y in evals]}


def test_wall_clock_sums_each_window():
    # windows of 100 steps at 50, 100 and 25 steps/s take 2, 1 and 4 seconds
    steps, seconds = wall_clock(toy_seed(0, [50.0, 100.0, 25.0], []))
    np.testing.assert_allclose(steps, [0, 100, 200, 300])
    np.testing.assert_allclose(seconds, [0, 2, 3, 7])


@pytest.mark.parametrize("bad", [float("nan"), 0.0, -3.0, None])
def test_wall_clock_refuses_a_window_without_a_rate(bad):
    with pytest.raises(ValueError, match=r"toy/short/baseline/seed=3/updates.csv: row 2 \(update 2, env_step 200\)"):
        wall_clock(toy_seed(3, [50.0, bad, 25.0], []))


def test_learning_curves_against_seconds():
    # seed 0: 10 s per 100 steps; seed 1: 5 s then 15 s. Both evaluated at steps 0, 100, 200.
    seeds = {0: toy_seed(0, [10.0, 10.0], [(0, 0.0), (100, 10.0), (200, 20.0)]),
             1: toy_seed(1, [20.0, 100 / 15], [(0, 0.0), (100, 30.0), (200, 60.0)])}
    c = learning_curves(seeds, points=5, stat="mean", reps=50, x="seconds")
    # seed 0 reaches step 200 at 20 s, seed 1 at 5 + 15 = 20 s: grid 0, 5, ..., 20 s
    np.testing.assert_allclose(c["x"], [0, 5, 10, 15, 20])
    np.testing.assert_allclose(c["steps"], c["x"])
    # seed 0: return 1 per second. Seed 1: 30 at 5 s, then +30 over the next 15 s (2 per second).
    np.testing.assert_allclose(c["per_seed"], [[0, 5, 10, 15, 20], [0, 30, 40, 50, 60]])
    np.testing.assert_allclose(c["point"], [0, 17.5, 25, 32.5, 40])
    by_steps = learning_curves(seeds, points=3, stat="mean", reps=50)
    np.testing.assert_allclose(by_steps["x"], [0, 100, 200])
    np.testing.assert_allclose(by_steps["steps"], by_steps["x"])


def test_learning_curves_seconds_needs_rows_in_time():
    seeds = {0: toy_seed(0, [10.0], [(0, 0.0), (150, 1.0)])}   # an eval past the last logged update
    with pytest.raises(ValueError, match="env_step 150 lies past the last logged update"):
        learning_curves(seeds, x="seconds")
    with pytest.raises(ValueError, match="x must be 'steps' or 'seconds'"):
        learning_curves(seeds, x="hours")
