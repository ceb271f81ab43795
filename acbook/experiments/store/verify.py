"""`acbook verify`: re-run committed seeds from scratch and prove them byte-identical.

Each sampled seed is run again in a temporary results root with the current code and spec;
`episodes.csv` and `evals.csv` must match the committed files byte for byte, and `updates.csv`
and a learner's own logs (SAC's `probes.csv`) cell for cell except the timing columns. The first
difference is named by file and row.

``max_steps`` re-runs only a prefix of a long run: the rerun stops after the first update that
reaches that many env steps, and its logs must equal the first rows of the committed ones. A run
that was resumed only approximately (EnvPool envs: see :mod:`acbook.envs`; a handoff
whose replay was not exact: :mod:`acbook.experiments.run.handoff`) is compared only up to that
resume. See specs/README.md.
"""

from __future__ import annotations

import fcntl
import math
import os
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from acbook.experiments.run import run_seed
from acbook.experiments.spec import SpecFile, resolve
from acbook.experiments.store import _read_raw, read_csv, read_json, integrity
from acbook.experiments.store.layout import SEED_GLOB, RunPath, seed_of
from acbook.experiments.store.staleness import why_stale
from acbook.kernels import cpu_kernels, native_bfloat16

BYTE_EXACT = ("episodes.csv", "evals.csv")
TIMING_COLUMNS = ("steps_per_s",)   # wall-clock: the only cells allowed to differ
ROUNDING_RTOL = 1e-3   # two CPUs' kernels, first update: Humanoid PPO measured 3e-4, Hopper 5e-6
SCRATCH_PREFIX = "acbook-verify-"   # the reruns' results root, in the system's temp folder
OWNER = ".owner"                    # in it: a file its verify holds locked while it lives


@dataclass
class Verdict:
    run_dir: str
    same: bool
    detail: str
    identical: bool = True   # False: the same up to float rounding (another CPU's kernels)


def committed_seeds(spec_file: SpecFile, profile: str, results: Path) -> list[tuple[str, int]]:
    """(variant, seed) of the finished runs under results/<id>/<profile>/, spec order."""
    base = results / spec_file.id / profile
    out = []
    for variant in spec_file.variant_names():
        seeds = []
        for d in (base / variant).glob(SEED_GLOB):
            seed = seed_of(d.name)
            if seed is not None and (d / "run.json").is_file() and read_json(d / "run.json").get("status") == "finished":
                seeds.append(seed)
        out += [(variant, s) for s in sorted(seeds)]
    return out


def sample(seeds: list[tuple[str, int]], k: int) -> list[tuple[str, int]]:
    """k of them, spread over the variants: each variant's first seed, then each one's second, ..."""
    by_variant: dict[str, list[int]] = {}
    for v, s in seeds:
        by_variant.setdefault(v, []).append(s)
    order = [(v, ss[i]) for i in range(max(map(len, by_variant.values()), default=0))
             for v, ss in by_variant.items() if i < len(ss)]
    return order[:k]


def first_difference(committed: Path, fresh: Path, prefix: bool = False) -> str | None:
    """None if the two logs agree (byte for byte, or for updates.csv outside the timing
    columns), else where they first differ: the file, the data row, both values. ``prefix``:
    the rerun's rows need only equal the first rows of the committed log."""
    if committed.name in BYTE_EXACT:
        a, b = committed.read_bytes().splitlines(), fresh.read_bytes().splitlines()
        for i, (x, y) in enumerate(zip(a, b)):
            if x != y:
                return f"{committed}: line {i + 1} differs:\n  committed {x.decode()}\n  rerun     {y.decode()}"
        same = len(a) >= len(b) if prefix else len(a) == len(b)
        return None if same else f"{committed}: {len(a)} lines committed, {len(b)} in the rerun"
    (ha, ra), (hb, rb) = _read_raw(committed), _read_raw(fresh)
    if ha != hb:
        return f"{committed}: header differs: committed {ha}, rerun {hb}"
    keep = [j for j, c in enumerate(ha) if c not in TIMING_COLUMNS]
    for i, (x, y) in enumerate(zip(ra, rb)):
        if [x[j] for j in keep] != [y[j] for j in keep]:
            col = next(ha[j] for j in keep if x[j] != y[j])
            return (f"{committed}: line {i + 2} differs in column {col!r}:\n  committed {','.join(x)}\n"
                    f"  rerun     {','.join(y)}")
    same = len(ra) >= len(rb) if prefix else len(ra) == len(rb)
    return None if same else f"{committed}: {len(ra)} rows committed, {len(rb)} in the rerun"


def learner_logs(info: dict) -> list[str]:
    """The learner's own CSVs a committed run wrote (``LOGS``, such as SAC's probes.csv): those its
    run.json checksums name besides the runner's three."""
    return sorted(n for n in info.get("checksums", {}) if n.endswith(".csv") and "/" not in n
                  and n not in (*BYTE_EXACT, "updates.csv"))


def rounding_horizon(spec, committed: Path) -> int:
    """Env steps over which a rerun on other CPU kernels must agree to float rounding: to the
    first logged update (an on-policy run), or to the end of the random steps (an off-policy one)."""
    rows = read_csv(committed / "updates.csv")
    first = int(rows[0]["env_step"]) if rows else 0
    return max(first, int(getattr(spec.algo, "learning_starts", 0) or 0))


def _numbers(cell: str) -> list[float] | None:
    try:
        return [float(x) for x in cell.split()] if cell else []
    except ValueError:
        return None


def within_rounding(committed: Path, fresh: Path, horizon: int, rtol: float = ROUNDING_RTOL,
                    extra: tuple[str, ...] = ()) -> tuple[str | None, float]:
    """(None, the largest relative difference) if every row of the three logs (and the ``extra``
    ones) up to env step ``horizon`` agrees with the rerun's to ``rtol`` (text cells exactly, timing
    columns aside); else (where they first differ, that difference)."""
    worst = 0.0
    for name in ("episodes.csv", "evals.csv", "updates.csv", *extra):
        (ha, ra), (hb, rb) = _read_raw(committed / name), _read_raw(fresh / name)
        if ha != hb:
            return f"{committed / name}: header differs: committed {ha}, rerun {hb}", math.inf
        step = ha.index("env_step")
        ra, rb = [r for r in ra if int(r[step]) <= horizon], [r for r in rb if int(r[step]) <= horizon]
        if len(ra) != len(rb):
            return f"{committed / name}: {len(ra)} rows up to env step {horizon:,} committed, {len(rb)} in the rerun", math.inf
        for i, (x, y) in enumerate(zip(ra, rb)):
            for col, u, v in zip(ha, x, y):
                if col in TIMING_COLUMNS or u == v:
                    continue
                nu, nv = _numbers(u), _numbers(v)
                if nu is None or nv is None or len(nu) != len(nv):
                    return f"{committed / name}: line {i + 2}, column {col!r}: committed {u}, rerun {v}", math.inf
                rel = max((abs(p - q) / (max(abs(p), abs(q)) or 1.0) for p, q in zip(nu, nv)), default=0.0)
                if rel > rtol:
                    return (f"{committed / name}: line {i + 2}, column {col!r} differs by {rel:.1e} relative "
                            f"(more than float rounding, {rtol:g}): committed {u}, rerun {v}"), rel
                worst = max(worst, rel)
    return None, worst


def kernels_then(info: dict) -> list | None:
    """The CPU kernels of every attempt of a committed run; None if it recorded none."""
    return info.get("kernels")


def exact_until(committed: Path, info: dict, spec) -> int | None:
    """Env steps up to which a rerun must reproduce the committed run: None (all of it) unless
    it was resumed only approximately (an EnvPool env, or a handoff whose replay did not
    rebuild the run exactly: `exact` false in its run.json entry); then the step of that resume."""
    sync = spec.env.backend == "gymnasium"
    inexact = [r for r in info.get("resumed", []) if not sync or r.get("exact") is False]
    if not inexact:
        return None
    update = inexact[0]["update"]
    rows = [r for r in read_csv(committed / "updates.csv") if r["update"] <= update]
    return int(rows[-1]["env_step"]) if rows else 0


def verify_seed(spec_file: SpecFile, profile: str, variant: str, seed: int, results: Path,
                scratch: Path, max_steps: int | None = None) -> Verdict:
    committed = RunPath(spec_file.id, profile, variant, seed, results).dir
    info = read_json(committed / "run.json")
    why = integrity.damage(committed, info) or why_stale(info, spec_file, profile, variant)
    if why:
        return Verdict(str(committed), False, f"not verifiable: {why}")
    spec = resolve(spec_file, profile, variant)
    exact = exact_until(committed, info, spec)
    if exact == 0:
        return Verdict(str(committed), False, "not verifiable: resumed before its first logged update "
                                              f"with env.backend {spec.env.backend!r}")
    if spec.train.warm_start is not None:   # the rerun starts from the same source, copied beside it
        why = _copy_warm_source(committed, spec, seed, scratch)
        if why:
            return Verdict(str(committed), False, f"not verifiable here: {why}")
    here, then = cpu_kernels(), kernels_then(info)
    same_kernels = then == [here]
    horizon = rounding_horizon(spec, committed)
    if (then is not None and not same_kernels) or emulates_bfloat16(spec):  # bytes cannot match, or slow here
        max_steps = horizon if max_steps is None else min(max_steps, horizon)
    limits = [s for s in (max_steps, exact) if s is not None and s < spec.train.total_steps]
    stop = min(limits, default=None)   # None: the whole run
    r = run_seed(spec, seed, profile=profile, variant=variant, results=scratch, progress=False, stop_at=stop)
    if r.status != ("finished" if stop is None else "interrupted"):
        return Verdict(str(committed), False, f"the rerun ended {r.status}: {r.error}")
    fresh = Path(r.run_dir)
    what = "" if stop is None else f"the first {r.env_steps:,} env steps: "
    extra = tuple(learner_logs(info))
    for name in (*BYTE_EXACT, "updates.csv", *extra):
        if not (committed / name).is_file():
            return Verdict(str(committed), False, f"{committed / name} is missing")
        if not (fresh / name).is_file():
            return Verdict(str(committed), False, f"the rerun wrote no {name}, which the committed run has")
        diff = first_difference(committed / name, fresh / name, prefix=stop is not None)
        if diff and same_kernels:
            return Verdict(str(committed), False, diff)
        if diff:
            return _rounding_verdict(committed, fresh, min(horizon, r.env_steps), diff, then, here, extra)
    also = "".join(f"; {n} identical" for n in extra)
    return Verdict(str(committed), True, f"{what}episodes.csv, evals.csv identical; updates.csv identical "
                                         f"except {', '.join(TIMING_COLUMNS)}{also}")


def emulates_bfloat16(spec) -> bool:
    """True where the spec asks for bfloat16 matmuls that this CPU would emulate (slowly)."""
    return getattr(spec.algo, "hidden_dtype", "float32") == "bfloat16" and not native_bfloat16()


def _kernel_names(kernels: list | None) -> str:
    if kernels is None:
        return "not recorded"
    return " then ".join("not recorded" if k is None else k["cpu_capability"] + (" with native bfloat16" if
                         k["bfloat16_native"] else "") for k in kernels)


def _rounding_verdict(committed: Path, fresh: Path, horizon: int, diff: str, then, here,
                      extra: tuple[str, ...] = ()) -> Verdict:
    """The verdict on a rerun on other (or unrecorded) CPU kernels whose bytes differ."""
    why, worst = within_rounding(committed, fresh, horizon, extra=extra)
    kernels = f"CPU kernels of the committed run: {_kernel_names(then)}; here: {_kernel_names([here])}"
    if why:
        return Verdict(str(committed), False, f"{why} ({kernels}; the first byte difference: {diff})")
    return Verdict(str(committed), True, identical=False, detail=(
        f"the same up to float rounding: every number of the first {horizon:,} env steps within "
        f"{worst:.1e} relative ({kernels}; byte-identical reruns need the committed run's kernels)"))


def _copy_warm_source(committed: Path, spec, seed: int, scratch: Path) -> str | None:
    """Copy a warm-started run's source (with its final checkpoint) into the scratch root."""
    from acbook.experiments.run import warm

    src = warm.source_dir(committed, spec, seed)
    if not (src / "ckpt" / "last.pt").is_file():
        return (f"it starts from {src}, whose final checkpoint is not on disk (checkpoints stay out of "
                f"git); rebuild it with `acbook run specs/{spec.train.warm_start.spec}.yaml --profile "
                f"{spec.train.warm_start.profile} --seed {seed}`")
    dest = RunPath.parse(src).at(scratch).dir
    if not dest.exists():
        shutil.copytree(src, dest, ignore=shutil.ignore_patterns("lock"))
    return None


def verify(spec_file: SpecFile, profile: str, results: Path, k: int = 1, on_verdict=None,
           max_steps: int | None = None) -> list[Verdict]:
    """Re-run `k` committed seeds (spread over variants) in a temporary results root (only their
    first `max_steps` env steps if given)."""
    chosen = sample(committed_seeds(spec_file, profile, results), k)
    if not chosen:
        raise FileNotFoundError(f"no finished results under {results / spec_file.id / profile}/ to verify")
    out = []
    with scratch_root() as scratch:
        for variant, seed in chosen:
            out.append(verify_seed(spec_file, profile, variant, seed, results, scratch, max_steps))
            if on_verdict:
                on_verdict(out[-1])
    return out


@contextmanager
def scratch_root():
    """A fresh ``acbook-verify-*`` folder in the temp folder, removed on the way out (an exception,
    Ctrl-C, the SIGTERM `acbook verify` turns into one). Its ``.owner`` file stays locked while this
    process lives, so the next verify removes a killed one's scratch (`clean_stale_scratch`)."""
    clean_stale_scratch()
    scratch = Path(tempfile.mkdtemp(prefix=SCRATCH_PREFIX))
    fd = os.open(scratch / OWNER, os.O_CREAT | os.O_RDWR, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield scratch
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
        os.close(fd)


def clean_stale_scratch(folder: str | Path | None = None) -> list[Path]:
    """Remove the ``acbook-verify-*`` folders in ``folder`` (default: the temp folder) whose verify
    is gone: their ``.owner`` lock is free (the OS drops it when a process dies, even by SIGKILL).
    Folders without one (not yet locked, or not acbook's) are left alone."""
    gone = []
    for d in sorted(Path(folder or tempfile.gettempdir()).glob(SCRATCH_PREFIX + "*")):
        try:
            fd = os.open(d / OWNER, os.O_RDWR)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:   # its verify is running
            os.close(fd)
            continue
        shutil.rmtree(d, ignore_errors=True)
        os.close(fd)
        gone.append(d)
    return gone
