"""Stage 5 of the pipeline, stats: results aggregated across seeds: IQM with stratified-bootstrap CIs, learning curves on a
common grid of env steps or wall-clock seconds, and the probability of improvement over the baseline.

Following Agarwal et al. (2021), "Deep RL at the Edge of the Statistical Precipice": report
the interquartile mean (mean of the middle 50% of runs) with a 95% bootstrap interval, and
P(X > Y) rather than a difference of means. Plain numpy; no pandas. See chapter 8.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from acbook.experiments.store import read_csv, read_json, integrity
from acbook.experiments.store.layout import RunPath, seed_of
from acbook.paths import results_dir


# ----------------------------------------------------------------------------------------
# Statistics

def iqm(scores: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """Interquartile mean: drop the lowest and highest 25% of scores, average the rest.

    With n scores, floor(n/4) are cut from each end (scipy.stats.trim_mean's convention).
    axis=None pools all scores (runs x tasks), as rliable does.
    """
    from scipy.stats import trim_mean

    x = np.asarray(scores, dtype=float)
    return trim_mean(x.reshape(-1) if axis is None else x, 0.25, axis=0 if axis is None else axis)


def stratified_bootstrap(scores: np.ndarray, stat: Callable[[np.ndarray], float], reps: int = 2000,
                         alpha: float = 0.05, seed: int = 0) -> tuple[float, float, float]:
    """(point, lo, hi): `stat` of `scores` [runs] or [runs, tasks] with a (1 - alpha) percentile
    interval. Each resample draws runs with replacement within each task (the strata)."""
    x = np.asarray(scores, dtype=float)
    x2 = x[:, None] if x.ndim == 1 else x
    n, k = x2.shape
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(reps, n, k))
    samples = np.take_along_axis(np.broadcast_to(x2, (reps, n, k)), idx, axis=1)
    stats = np.array([stat(s if x.ndim > 1 else s[:, 0]) for s in samples])
    lo, hi = np.quantile(stats, [alpha / 2, 1 - alpha / 2])
    return float(stat(x)), float(lo), float(hi)


def iqm_ci(scores: np.ndarray, reps: int = 2000, alpha: float = 0.05, seed: int = 0) -> tuple[float, float, float]:
    """IQM across runs with a 95% stratified-bootstrap interval: (point, lo, hi)."""
    return stratified_bootstrap(scores, iqm, reps, alpha, seed)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) + P(X = Y) / 2 over all pairs of runs: the Mann-Whitney U statistic over n*m."""
    x, y = np.asarray(x, dtype=float)[:, None], np.asarray(y, dtype=float)[None, :]
    return float(((x > y) + 0.5 * (x == y)).mean())


def probability_of_improvement_ci(x: np.ndarray, y: np.ndarray, reps: int = 2000, alpha: float = 0.05,
                                  seed: int = 0) -> tuple[float, float, float]:
    """P(X > Y) with a bootstrap interval; x and y are resampled independently (two strata)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    rng = np.random.default_rng(seed)
    xs = x[rng.integers(0, len(x), size=(reps, len(x)))]
    ys = y[rng.integers(0, len(y), size=(reps, len(y)))]
    stats = ((xs[:, :, None] > ys[:, None, :]) + 0.5 * (xs[:, :, None] == ys[:, None, :])).mean(axis=(1, 2))
    lo, hi = np.quantile(stats, [alpha / 2, 1 - alpha / 2])
    return probability_of_improvement(x, y), float(lo), float(hi)


# ----------------------------------------------------------------------------------------
# Loading results

def load_runs(spec_id: str, profile: str, results: str | Path | None = None, finished_only: bool = True) -> dict:
    """{variant: {seed: {"run": run.json, "evals": rows, "episodes": rows, "updates": rows,
    "probes": rows}}} (``probes``: a learner's own CSV, SAC's critic probes; [] without one).

    Each finished seed's files are checked against the checksums in its run.json first: a
    damaged one raises DamagedFile naming the file (default results: the project's)."""
    base = Path(results if results is not None else results_dir()) / spec_id / profile
    out: dict = {}
    for vdir in sorted(p for p in base.iterdir() if p.is_dir() and p.name != "report") if base.exists() else []:
        for sdir in sorted(vdir.iterdir()):
            seed = seed_of(sdir.name)
            if seed is None or not (sdir / "run.json").exists():
                continue
            run = read_json(sdir / "run.json")
            if finished_only and run.get("status") != "finished":
                continue
            if run.get("status") == "finished":
                integrity.verify(sdir, run)
            logs = {k: read_csv(sdir / f"{k}.csv") if (sdir / f"{k}.csv").exists() else []
                    for k in ("evals", "episodes", "updates", "probes")}
            out.setdefault(vdir.name, {})[seed] = {"run": run, **logs}
    return out


def final_scores(seeds: dict, last: int = 1) -> np.ndarray:
    """Per seed (sorted by seed), the mean eval return over its `last` evaluations."""
    return np.array([np.mean([r["mean_return"] for r in seeds[s]["evals"][-last:]]) for s in sorted(seeds)])


def wall_clock(run: dict) -> tuple[np.ndarray, np.ndarray]:
    """(steps, seconds): the training seconds a seed had spent when it reached each logged env step.

    Built from updates.csv: a row's window took (env_step - previous env_step) / steps_per_s
    seconds (the runner measures each logging window with perf_counter, evaluation and
    checkpoints included, the time between a stop and its resume not; the window a resume falls
    in is timed from the resume, so its steps before the stop are counted at the rate after it).
    Starts at (0, 0). A row
    whose steps_per_s is missing, NaN or not positive cannot be placed in time: it raises a
    ValueError naming the seed's updates.csv and the row, rather than being skipped (skipping
    would silently drop that window's seconds and shift every later point). See specs/README.md.
    """
    info = run.get("run", {})
    where = RunPath(*(info.get(k, "?") for k in ("spec_id", "profile", "variant", "seed")), root=Path()).name + "/updates.csv"
    rows = run.get("updates") or []
    if not rows:
        raise ValueError(f"{where}: no rows, so no wall-clock times")
    steps, seconds = [0.0], [0.0]
    for i, r in enumerate(rows, start=1):
        step, rate = r.get("env_step"), r.get("steps_per_s")
        if not isinstance(rate, (int, float)) or not np.isfinite(rate) or rate <= 0:
            raise ValueError(f"{where}: row {i} (update {r.get('update', '?')}, env_step {step}) has steps_per_s "
                             f"{rate!r}; a positive number is needed to place it in time")
        if not isinstance(step, (int, float)) or step <= steps[-1]:
            raise ValueError(f"{where}: row {i} (update {r.get('update', '?')}) has env_step {step!r}, "
                             f"not above the previous row's {steps[-1]:g}")
        seconds.append(seconds[-1] + (step - steps[-1]) / rate)
        steps.append(float(step))
    return np.array(steps), np.array(seconds)


def eval_curve(run: dict, x: str = "steps") -> dict:
    """One seed's deterministic evaluations as a curve: {"x": [E], "mean": [E], "std": [E]}.

    ``mean`` and ``std`` are evals.csv's mean_return and std_return (over the evaluation's
    episodes, not over seeds). x: "steps" (env steps) or "seconds" (training wall-clock, from
    `wall_clock`). With "seconds", evaluations past the last logged update are left out: a run
    that is still writing may have logged an evaluation before the update row that times it.
    See chapter 11.
    """
    if x not in ("steps", "seconds"):
        raise ValueError(f"x must be 'steps' or 'seconds', got {x!r}")
    rows = run.get("evals") or []
    at = np.array([r["env_step"] for r in rows], float)
    mean = np.array([r["mean_return"] for r in rows], float)
    std = np.array([r["std_return"] for r in rows], float)
    if x == "seconds":
        clock_steps, clock_seconds = wall_clock(run)
        keep = at <= clock_steps[-1]
        at, mean, std = np.interp(at[keep], clock_steps, clock_seconds), mean[keep], std[keep]
    return {"x": at, "mean": mean, "std": std}


def eval_at(run: dict, step: float) -> float | None:
    """A seed's evaluation return at env step ``step``, interpolated linearly between the two
    evaluations around it; None when the seed has not evaluated at or past ``step`` yet."""
    c = eval_curve(run)
    if not len(c["x"]) or c["x"][-1] < step:
        return None
    return float(np.interp(step, c["x"], c["mean"]))


def learning_curves(seeds: dict, points: int = 50, source: str = "evals", stat: str = "iqm",
                    reps: int = 1000, alpha: float = 0.05, seed: int = 0, x: str = "steps") -> dict:
    """Per-seed curves interpolated on a common grid, with a bootstrap band.

    source: "evals" (mean_return of each evaluation) or "episodes" (training returns).
    x: "steps" (env steps) or "seconds" (each seed's own training wall-clock, from its
    updates.csv: see `wall_clock`; a row's seconds are interpolated at its env_step).
    The grid runs from the first to the last x every seed reached. Returns
    {"x": [P], "steps": [P], "per_seed": [S, P], "point": [P], "lo": [P], "hi": [P], "seeds": [S]};
    "steps" is the grid itself with x="steps" and, with x="seconds", the grid too (kept so that
    plot_curves and older callers work on either).
    """
    if x not in ("steps", "seconds"):
        raise ValueError(f"x must be 'steps' or 'seconds', got {x!r}")
    key = "mean_return" if source == "evals" else "return"
    curves = []
    for s in sorted(seeds):
        rows = seeds[s][source]
        if rows:
            at = np.array([r["env_step"] for r in rows], float)
            if x == "seconds":
                clock_steps, clock_seconds = wall_clock(seeds[s])
                if at[-1] > clock_steps[-1]:
                    raise ValueError(f"seed {s}: a {source} row at env_step {at[-1]:g} lies past the last "
                                     f"logged update (env_step {clock_steps[-1]:g}); its time is unknown")
                at = np.interp(at, clock_steps, clock_seconds)
            curves.append((at, np.array([r[key] for r in rows], float)))
    if not curves:
        raise ValueError(f"no {source} rows to build curves from")
    start, stop = max(c[0][0] for c in curves), min(c[0][-1] for c in curves)
    grid = np.linspace(start, stop, points) if stop > start else np.array([stop])
    per_seed = np.stack([np.interp(grid, xs, y) for xs, y in curves])
    f = iqm if stat == "iqm" else np.mean
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(per_seed), size=(reps, len(per_seed)))
    boot = per_seed[idx]                                   # [reps, S, P]
    boot_stat = np.array([f(b, axis=0) for b in boot])      # [reps, P]
    lo, hi = np.quantile(boot_stat, [alpha / 2, 1 - alpha / 2], axis=0)
    return {"x": grid, "steps": grid, "per_seed": per_seed, "point": np.asarray(f(per_seed, axis=0)),
            "lo": lo, "hi": hi, "seeds": sorted(seeds)}


def summary(spec_id: str, profile: str, results: str | Path | None = None, baseline: str = "baseline",
            last: int = 1, reps: int = 2000) -> dict:
    """{variant: {"n": seeds, "iqm": (point, lo, hi), "p_improvement": (p, lo, hi) vs baseline}}."""
    runs = load_runs(spec_id, profile, results)
    base = final_scores(runs[baseline], last) if baseline in runs else None
    out = {}
    for variant, seeds in runs.items():
        x = final_scores(seeds, last)
        row = {"n": len(x), "iqm": iqm_ci(x, reps)}
        if base is not None and variant != baseline:
            row["p_improvement"] = probability_of_improvement_ci(x, base, reps)
        out[variant] = row
    return out


def plot_curves(ax, curves: dict, xlabel: str = "environment steps", ylabel: str = "return (IQM)"):
    """Plot {label: learning_curves(...)} on a matplotlib Axes: a line and a shaded CI band each."""
    for label, c in curves.items():
        grid = c.get("x", c["steps"])
        (line,) = ax.plot(grid, c["point"], label=label)
        ax.fill_between(grid, c["lo"], c["hi"], color=line.get_color(), alpha=0.25, linewidth=0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if curves:
        ax.legend(frameon=False)
    return ax


# ----------------------------------------------------------------------------------------
# Saying what the statistics are at small n (chapter 11)

def iqm_label(n: int) -> str:
    """What :func:`iqm` of ``n`` scores is, in words: "IQM", or "mean of n" when floor(n/4) = 0
    and the 25% trim cuts nothing (n < 4). See chapter 11."""
    n = int(n)
    return "IQM" if n // 4 else f"mean of {n}"


def bootstrap_is_range(n: int, alpha: float = 0.05) -> bool:
    """True when the (1 − alpha) percentile bootstrap interval of :func:`iqm` of n distinct scores
    is their range [min, max]. With k = floor(n/4) cut from each end, a resample's IQM is the lowest
    score when at least n − k of its n draws are that score, each with probability 1/n; when that
    binomial tail is at least alpha/2, the interval's lower end is the lowest score (and by symmetry
    its upper end the highest). At alpha = 0.05 that holds for n ≤ 4 (1/27 for n = 3, about 0.051
    for n = 4), not from n = 5 on. See chapter 11."""
    from math import comb

    n = int(n)
    k, p = n // 4, 1 / n
    tail = sum(comb(n, j) * p ** j * (1 - p) ** (n - j) for j in range(n - k, n + 1))
    return tail >= alpha / 2


def ci_label(n: int, alpha: float = 0.05) -> str:
    """How to name :func:`iqm_ci`'s interval for n seeds: "95% bootstrap CI", or, where it is the
    range of the seeds (:func:`bootstrap_is_range`), "range of the n seeds". See chapter 11."""
    level = f"{1 - alpha:.0%}"
    n = int(n)
    return f"range of the {n} seed{'s' * (n > 1)}" if bootstrap_is_range(n, alpha) else f"{level} bootstrap CI"
