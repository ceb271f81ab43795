"""The `acbook` command: list, validate, config, run, sweep, handoff, report, stale, verify, render.
See specs/README.md; `acbook COMMAND --help` gives each command's purpose, an example and its defaults.

Exit codes: 0 success; 1 a bad spec, a failed run, a refused or damaged run dir, stale results,
an unwritable results folder; 2 bad usage; 130 / 143 stopped by SIGINT / SIGTERM.
Errors about files name the file and the cause, without a traceback.
"""

from __future__ import annotations

import argparse
import difflib
import os
import shlex
import signal
import sys
from pathlib import Path

from acbook.experiments.spec import (BASELINE, SET_FLAG, SpecError, load_spec, parse_sets, resolve, resolve_all,
                                     set_variant_name)


NONFINITE_HINT = ("hint: a non-finite loss recurs: the same command resumes from the last good checkpoint and "
                  "fails there again; change the spec (a smaller learning rate, say) and rerun with --force, "
                  "which moves the failed run aside")


def _err(msg: str) -> int:
    print(f"acbook: {msg}", file=sys.stderr)
    return 1


def _seed(text: str) -> int:
    from acbook.configs import SEED_MAX

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer seed, got {text!r}") from None
    if not 0 <= v <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"a seed must be in [0, 2**32), got {v}")
    return v


def _results(a: argparse.Namespace):
    from acbook.paths import results_dir

    return a.results if a.results is not None else results_dir()


def _shown(path: Path) -> str:
    """``path`` as the user would type it from here: relative to the working directory unless that
    climbs out more than one folder."""
    rel = os.path.relpath(path)
    return str(path) if rel.startswith(os.path.join("..", "..")) else rel


def _spec_hint(path: str) -> str:
    """' (did you mean specs/x.yaml?)' for a spec path that names no file: the file of that name in
    the project's specs/, else the close matches among its files ('' if none)."""
    from acbook.paths import specs_dir

    folder = specs_dir()
    files = {f.stem: f for f in sorted(folder.glob("*.yaml"))} if folder.is_dir() else {}
    stem = Path(path).name.removesuffix(".yaml").removesuffix(".yml")
    names = [stem] if stem in files else difflib.get_close_matches(stem, list(files), n=3, cutoff=0.6)
    return f" (did you mean {' or '.join(_shown(files[n]) for n in names)}?)" if names else ""


def _load(path: str):
    """A spec file, refused if another file in its folder has the same id; a path that names no
    file gets the spec in specs/ it probably meant."""
    from acbook.experiments.spec.catalog import duplicate_id_error

    if not Path(path).exists() and (hint := _spec_hint(path)):
        raise SpecError([("", f"no such spec file: {path}{hint}")], path)
    sf = load_spec(path)
    dup = duplicate_id_error(sf)
    if dup:
        raise dup
    return sf


def cmd_validate(a: argparse.Namespace) -> int:
    bad = 0
    for path in a.specs:
        try:
            combos = resolve_all(_load(path))
        except SpecError as e:
            print(e, file=sys.stderr)
            bad += 1
            continue
        profiles = sorted({p for p, _ in combos})
        variants = list(dict.fromkeys(v for _, v in combos))
        print(f"ok  {path}: {len(profiles)} profiles ({', '.join(profiles)}) x "
              f"{len(variants)} variants ({', '.join(variants)})")
    return 1 if bad else 0


def _summary(results: list, total: int) -> str:
    """One line: how many finished, were skipped, failed, were interrupted, never started."""
    counts: dict[str, int] = {}
    for r in results:
        counts[r.status] = counts.get(r.status, 0) + 1
    counts["not started"] = counts.get("not started", 0) + total - len(results)
    return f"{total} runs: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items()) if n)


def _stopped(results: list, total: int) -> int:
    from acbook.experiments.run import signals

    sig = signals.requested() or signal.SIGINT
    todo = [r.run_dir for r in results if r.status in ("interrupted", "not started", "failed")]
    print(f"stopped by {signal.Signals(sig).name}: {_summary(results, total)}; "
          "the same command resumes the interrupted and runs the rest"
          + (f" ({len(todo)} to rerun)" if todo else ""), file=sys.stderr)
    return signals.exit_code(sig)


def _note_emulation(every: dict, profile: str, variants) -> None:
    """Say (stderr) when the bfloat16 of a spec's runs (``every``: its resolve_all; ``variants``:
    None, all) would be emulated, slowly, on this CPU, and which of its variants run in float32."""
    from acbook.kernels import emulation_note

    dtype = {v: getattr(s.algo, "hidden_dtype", "float32") for (p, v), s in every.items() if p == profile}
    fast = [v for v, d in dtype.items() if d == "float32"]
    for note in dict.fromkeys(emulation_note(d) for v, d in dtype.items() if variants is None or v in variants):
        if note:
            hint = f" This spec's float32 runs: --variant {' '.join(fast)}." if fast else ""
            print(f"note: {note}{hint}", file=sys.stderr)


def _learner_refused(a: argparse.Namespace) -> int | None:
    """Exit code 2 with one line if ``--learner`` cannot run (checked before any run folder is touched)."""
    from acbook.experiments.spec.algos import LearnerError, learner_class

    if a.learner is None:
        return None
    try:
        learner_class(a.learner)
    except LearnerError as e:
        print(f"acbook: --learner: {e}", file=sys.stderr)
        return 2
    return None


def cmd_run(a: argparse.Namespace) -> int:
    from acbook.experiments.run import signals
    from acbook.experiments.run import RunResult, check_run_dir, run_dir_for, run_seed

    if (refused := _learner_refused(a)) is not None:
        return refused
    sf = _load(a.spec)
    sets = parse_sets(a.set)
    spec = resolve(sf, a.profile, a.variant, sets)
    every = resolve_all(sf)   # a spec with any bad profile x variant starts nothing
    _note_emulation(every, a.profile, [a.variant])
    seeds = a.seed if a.seed is not None else spec.seeds
    progress = False if a.no_progress else None
    results = _results(a)
    folder, record = _set_variant(a.variant, sets)
    for seed in seeds:   # refuse before the first seed runs
        check_run_dir(run_dir_for(spec, a.profile, folder, seed, results), spec, a.learner, a.force,
                      a.approximate_resume)
    done: list[RunResult] = []
    with signals.stop_on_signals():
        for seed in seeds:
            if signals.requested():
                break
            try:
                r = run_seed(spec, seed, profile=a.profile, variant=folder, results=results, force=a.force,
                             progress=progress, learner=a.learner, approximate_resume=a.approximate_resume,
                             overrides=record)
            except signals.Interrupted:
                done.append(RunResult(str(run_dir_for(spec, a.profile, folder, seed, results)), "interrupted"))
                break
            done.append(r)
            if r.status == "failed":
                print(f"failed    {r.run_dir}: {r.error} (last good checkpoint kept)", file=sys.stderr)
                if r.nonfinite:
                    print(NONFINITE_HINT, file=sys.stderr)
            elif r.status == "interrupted":
                break
            else:
                ev = f"final eval {r.final_eval:.2f}" if r.final_eval is not None else ""
                print(f"{r.status:<9} {r.run_dir}  {r.env_steps} steps, {r.updates} updates  {ev}")
        if signals.requested():
            return _stopped(done, len(seeds))
    return 1 if any(r.status == "failed" for r in done) else 0


def _set_variant(variant: str, sets: dict) -> tuple[str, dict | None]:
    """(the variant folder, run.json's ``set`` record) of a run with the command line's --set."""
    if not sets:
        return variant, None
    return set_variant_name(variant, sets), {"variant": variant, "overrides": sets}


def cmd_config(a: argparse.Namespace) -> int:
    from acbook.experiments.run import run_dir_for
    from acbook.experiments.store.layout import seed_folder

    sf = _load(a.spec)
    sets = parse_sets(a.set)
    spec = resolve(sf, a.profile, a.variant, sets)
    folder, _ = _set_variant(a.variant, sets)
    given = "".join(f" --set {shlex.quote(x)}" for x in a.set or [])
    print(f"# {a.spec} --profile {a.profile} --variant {a.variant}{given}")
    print(f"# spec hash {spec.content_hash()}; runs go to "
          f"{run_dir_for(spec, a.profile, folder, 0, _results(a)).parent}/{seed_folder('<k>')}/")
    print(spec.to_yaml(), end="")
    return 0


def cmd_list(a: argparse.Namespace) -> int:
    from acbook.experiments.spec.catalog import load_all
    from acbook.paths import repo_root

    root = Path(a.root) if a.root is not None else repo_root()
    folder = root / "specs"
    if not folder.is_dir():
        return _err(f"{folder}: no such folder (the specs of --root {root})" if a.root is not None
                    else f"{folder}: no such folder")
    skipped: list[tuple[str, str]] = []
    specs, problems = load_all(folder, skipped)
    for path, why in skipped:   # named, not fatal, as in `acbook stale`
        print(f"skipped   {os.path.relpath(path, root)}: not a valid spec ({why})", file=sys.stderr)
    for path, why in problems:
        print(f"skipped   {os.path.relpath(path, root)}: {why}", file=sys.stderr)
    for spec_id, sf in sorted(specs.items(), key=lambda item: Path(item[1].source).name):
        print(f"{os.path.relpath(sf.source, root)}  id {spec_id}" + (f"  report {sf.report}" if sf.report else ""))
        print(f"  profiles: {', '.join(_budget(sf, p) for p in sf.profiles)}")
        print(f"  variants: {', '.join(sf.variant_names())}")
    if not specs:
        print(f"no valid specs in {os.path.relpath(folder, root)}/")
    return 0


def _budget(sf, profile: str) -> str:
    """'smoke (2,000 steps x 2 seeds)': a profile's budget (its name alone if it does not resolve)."""
    try:
        spec = resolve(sf, profile)
    except SpecError:
        return profile
    n = len(spec.seeds)
    return f"{profile} ({spec.train.total_steps:,} steps x {n} seed{'s' if n != 1 else ''})"


def _no_results(a: argparse.Namespace, spec_id: str, what: str, purpose: str) -> int | None:
    """Exit 1 with one line when ``<results>/<id>/<profile>/`` holds no run (the folder missing, or
    no run.json in it), naming the folder and the sweep that makes it, with the user's --results."""
    runs = Path(_results(a)) / spec_id / a.profile
    from acbook.experiments.store.layout import SEED_GLOB

    if any(runs.glob(f"*/{SEED_GLOB}/run.json")):
        return None
    why = "no such folder" if not runs.is_dir() else "no run.json under it"
    where = f" --results {shlex.quote(str(a.results))}" if a.results is not None else ""
    return _err(f"no {what} under {runs}/{purpose} ({why}); make them with "
                f"`acbook sweep {shlex.quote(a.spec)} --profile {a.profile}{where}`")


def cmd_handoff(a: argparse.Namespace) -> int:
    from acbook.experiments.run import handoff, run_dir_for

    spec = resolve(_load(a.spec), a.profile, a.variant)
    results = _results(a)
    for seed in a.seed if a.seed is not None else spec.seeds:
        run_dir = run_dir_for(spec, a.profile, a.variant, seed, results)
        info = handoff.write(run_dir)
        size = sum(f.stat().st_size for f in handoff.folder(run_dir).iterdir()) / 2**20
        print(f"handoff   {handoff.folder(run_dir)}  update {info['updates']}, {info['env_steps']} steps, "
              f"{size:.1f} MiB")
    return 0


def cmd_sweep(a: argparse.Namespace) -> int:
    from acbook.experiments.run import signals
    from acbook.experiments.sweep import sweep

    if (refused := _learner_refused(a)) is not None:
        return refused
    sf = _load(a.spec)
    sets = parse_sets(a.set)
    for variant in a.variant or [BASELINE]:
        resolve(sf, a.profile, variant, sets)
    _note_emulation(resolve_all(sf), a.profile, a.variant or None)
    if a.backend == "process" and a.jobs > _cpus():
        print(f"warning: --jobs {a.jobs} is more than the {_cpus()} CPUs this process may use; the runs "
              "will share them (each seed is as fast with fewer jobs)", file=sys.stderr)
    with signals.stop_on_signals():
        results = sweep(sf, a.profile, jobs=a.jobs, backend=a.backend, address=a.address, results=_results(a),
                        variants=a.variant, seeds=a.seed, force=a.force, learner=a.learner, sets=sets)
        if signals.requested():
            return _stopped(results, len(results))
    failed = [r for r in results if r.status == "failed"]
    busy = [r for r in results if r.status == "busy"]
    print(_summary(results, len(results)))
    if failed:
        print("to rerun: " + " ".join(r.run_dir for r in failed), file=sys.stderr)
    if any(r.nonfinite for r in failed):
        print(NONFINITE_HINT, file=sys.stderr)
    if busy:
        print("busy (another process is running them; the same command skips or resumes them once it ends): "
              + " ".join(r.run_dir for r in busy), file=sys.stderr)
    return 1 if failed or busy else 0


def cmd_report(a: argparse.Namespace) -> int:
    try:
        import nbconvert  # noqa: F401
        import papermill  # noqa: F401
    except ImportError:
        return _err("acbook report needs papermill, jupytext and nbconvert: pip install 'acbook[book]'")
    from papermill.exceptions import PapermillExecutionError

    from acbook.book.report import OutsideReport, report

    from acbook.experiments.run.signals import Interrupted

    def stop(signum, frame):   # as Ctrl-C: the staging folder goes, the previous report stays
        raise Interrupted(signum)

    sf = _load(a.spec)
    resolve(sf, a.profile)
    if sf.report and (missing := _no_results(a, sf.id, "results", " to report")) is not None:
        return missing
    before = signal.signal(signal.SIGTERM, stop)
    try:
        notebook, html = report(a.spec, a.profile, _results(a), allow_stale=a.allow_stale,
                                allow_outside=a.allow_outside_report)
    except PapermillExecutionError as e:
        return _err(f"the report notebook failed: {e.ename}: {e.evalue}")
    except OutsideReport as e:
        return _err(str(e))
    finally:
        signal.signal(signal.SIGTERM, before)
    print(f"report    {notebook}")
    print(f"html      {html}")
    return 0


def cmd_stale(a: argparse.Namespace) -> int:
    from acbook.experiments.store.staleness import stale_results
    from acbook.paths import repo_root

    root = a.root if a.root is not None else repo_root()
    if not os.path.isdir(root):
        return _err(f"--root {root}: no such folder")
    skipped: list[tuple[str, str]] = []
    stale = stale_results(root, skipped=skipped)
    for path, why in skipped:   # named, not fatal: each fails its own `acbook validate`
        print(f"skipped   {os.path.relpath(path, root)}: not a valid spec ({why})", file=sys.stderr)
    for run_dir, reason in stale:
        print(f"stale     {run_dir}: {reason}")
    if not stale:
        print("all committed results match their specs")
    return 1 if stale else 0


def cmd_verify(a: argparse.Namespace) -> int:
    from pathlib import Path

    from acbook.experiments.store.verify import verify

    sf = _load(a.spec)
    resolve(sf, a.profile)
    if (missing := _no_results(a, sf.id, "finished results", " to verify")) is not None:
        return missing

    def show(v):
        word = ("identical" if v.identical else "rounding") if v.same else "DIFFERS"
        print(f"{word:<9} {v.run_dir}: {v.detail}", flush=True)

    from acbook.experiments.run.signals import Interrupted

    def stop(signum, frame):   # a rerun has nothing worth keeping: stop now, and remove the scratch on the way
        raise Interrupted(signum)

    before = signal.signal(signal.SIGTERM, stop)
    try:
        verdicts = verify(sf, a.profile, Path(_results(a)), a.sample, on_verdict=show, max_steps=a.max_steps)
    finally:
        signal.signal(signal.SIGTERM, before)
    bad = sum(not v.same for v in verdicts)
    rounding = sum(v.same and not v.identical for v in verdicts)
    print(f"{len(verdicts) - bad - rounding} of {len(verdicts)} re-run seeds identical to the committed results"
          + (f", {rounding} the same up to float rounding (other CPU kernels)" if rounding else ""))
    return 1 if bad else 0


def _sizeless(env_id: str) -> bool:
    """True when the gymnasium env ``env_id`` takes no frame size (width, height): CartPole and the
    other classic-control envs draw at their own size, which ``acbook render`` cannot ask for."""
    import inspect

    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    try:
        entry = gym.spec(env_id).entry_point
        params = inspect.signature(load_env_creator(entry) if isinstance(entry, str) else entry).parameters
    except Exception:   # not a gymnasium id, or nothing to inspect: render_run says what is wrong
        return False
    return "width" not in params and not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def cmd_render(a: argparse.Namespace) -> int:
    from acbook import render
    from acbook.experiments.run import run_dir_for

    if (refused := _learner_refused(a)) is not None:
        return refused
    spec = resolve(_load(a.spec), a.profile, a.variant)
    import torch

    seed = a.seed if a.seed is not None else spec.seeds[0]
    run_dir = run_dir_for(spec, a.profile, a.variant, seed, _results(a))
    torch.set_num_threads(1)
    try:
        r = render.render_run(run_dir, frames=a.frames, size=a.size, every=a.every, learner=a.learner)
    except (render.NotRenderable, render.RenderUnavailable) as e:
        msg = str(e)
        if a.results is not None:   # the command it suggests, with the user's own --results
            from acbook.experiments.store.integrity import render_command

            cmd = render_command(run_dir, "run")
            msg = msg.replace(f"`{cmd}`", f"`{cmd} --results {shlex.quote(str(a.results))}`")
        return _err(msg)
    except TypeError:   # the run's checks passed; gymnasium refused the frame size render asks for
        if not _sizeless(spec.env.id):
            raise
        return _err(f"{a.spec}: env.id: {spec.env.id} draws its frames at its own size (it takes no width and "
                    "height), and acbook render draws only envs that take a frame size, such as the MuJoCo ones")
    folder = run_dir / "render"
    sizes = ", ".join(f"{n} {(folder / n).stat().st_size / 1024:.0f} KiB" for n in (render.CLIP, render.STRIP))
    ep, fr = r["episode"], r["frames"]
    print(f"rendered  {folder}: return {ep['return']:.2f} in {ep['steps']} steps; {fr['count']} frames of "
          f"{fr['size'][0]}x{fr['size'][1]} at {r['frames_per_s']} frames/s; {sizes}")
    return 0


def _size(text: str) -> tuple[int, int]:
    w, _, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = (0, 0)
    if min(size) < 1:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, like 320x240, got {text!r}")
    return size


def _at_least_one(what: str = ""):
    """An argparse type: a whole number >= 1 (``what`` names its unit in the error)."""
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            n = 0
        if n < 1:
            raise argparse.ArgumentTypeError(f"expected a whole number{what} >= 1, got {text!r}")
        return n
    return parse


_count, _positive_int = _at_least_one(), _at_least_one(" of env steps")


def _cpus() -> int:
    """The CPUs this process may run on (its affinity mask, where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


SPEC_HELP = "a spec file, such as specs/sac-pendulum.yaml (`acbook list` shows them)"
PROFILE_DEFAULTS = "run, sweep and config default to smoke; report, verify and render to short; handoff to full"
SET_HELP = ("override one setting, as a variant would: a dotted key and a YAML value (algo.actor_lr=1e-4, "
            "network.hidden=[32,32]); repeatable. The run goes to a variant folder of its own, named from the "
            "overrides (set-algo_actor_lr-1e-4), and run.json records them (default: none)")


def _version_text() -> str:
    """'acbook 0.1.0 (git <commit>, clean)': the package version and, in a git checkout, the commit and
    whether the code differs from it, as run.json's provenance records them."""
    import acbook
    from acbook.experiments.store import git_state

    line = f"acbook {acbook.__version__}"
    git = git_state(Path(acbook.__file__).resolve().parent.parent)   # the checkout provenance() reads
    if not git["commit"]:
        return f"{line} (not a git checkout)"
    n = len(git["changed"])
    state = f"dirty: {n}{'+' if n == 20 else ''} changed file{'s' if n != 1 else ''}" if git["dirty"] else "clean"
    return f"{line} (git {git['commit']}, {state})"


class _Version(argparse.Action):
    """--version, computed only when asked (it runs git)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="print acbook's version and git commit, then exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print(_version_text())
        parser.exit()


def _command(sub, name: str, summary: str, what: str, examples: str, func):
    q = sub.add_parser(name, help=summary, description=f"{summary[0].upper()}{summary[1:]}.\n\n{what}",
                       epilog="examples:\n" + examples, formatter_class=argparse.RawDescriptionHelpFormatter)
    q.set_defaults(func=func)
    return q


def _results_arg(q):
    q.add_argument("--results", default=None, metavar="DIR",
                   help="results root (default: results/ in the project root)")


def _spec_arg(q):
    q.add_argument("spec", metavar="SPEC", help=SPEC_HELP)


def _profile_arg(q, default: str):
    q.add_argument("--profile", default=default,
                   help=f"the budget: smoke | short | full | ... (default: %(default)s; {PROFILE_DEFAULTS})")


def _common(q):
    _spec_arg(q)
    _profile_arg(q, "smoke")
    q.add_argument("--seed", type=_seed, nargs="+", help="seeds to run (default: the profile's seeds)")
    q.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    _results_arg(q)
    q.add_argument("--force", action="store_true",
                   help="move aside (never delete) run dirs of a different spec or learner, or damaged ones")
    q.add_argument("--learner", metavar="MODULE:CLASS",
                   help="use this learner class instead of the one registered for algo.name "
                        "(default: the registered one)")


def _inspect_commands(sub) -> None:
    """list, validate, config, stale: commands that read specs and results."""
    li = _command(sub, "list", "show the specs in specs/ with their profiles and variants",
                 "One entry per valid spec: its file, id and report, each profile's budget (env steps x seeds)\n"
                 "and the variants (baseline first). A file that is not a valid spec is named on a `skipped`\n"
                 "line (stderr) and the others are still listed; `acbook validate FILE` says what is wrong.",
                 "  acbook list\n  acbook list --root ../other-project", cmd_list)
    li.add_argument("--root", default=None, metavar="DIR",
                    help="project root whose specs/ to list (default: this checkout, or $ACBOOK_ROOT)")

    v = _command(sub, "validate", "check spec files (every profile x variant)",
                "Resolves every profile x variant of each SPEC and prints every error at once, each with its\n"
                "dotted path; exit 1 if any file has one.",
                "  acbook validate specs/sac-pendulum.yaml\n  acbook validate specs/*.yaml", cmd_validate)
    v.add_argument("specs", nargs="+", metavar="SPEC", help=SPEC_HELP)

    c = _command(sub, "config", "print the resolved spec of one profile and variant as YAML",
                "What `acbook run` with the same arguments would train: the spec file with the profile's,\n"
                "then the variant's, then each --set's overrides applied and validated, every default filled\n"
                "in, as the spec.yaml a run writes. Comment lines give the spec hash and the run folder.",
                "  acbook config specs/sac-pendulum.yaml --profile short --variant fixed_alpha\n"
                "  acbook config specs/sac-pendulum.yaml --set algo.actor_lr=1e-4 --set train.total_steps=500",
                cmd_config)
    _spec_arg(c)
    _profile_arg(c, "smoke")
    c.add_argument("--variant", default=BASELINE, help="the variant (default: %(default)s)")
    c.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    _results_arg(c)

    st = _command(sub, "stale", "list committed results whose spec has changed",
                 "A run is stale when its recorded spec hash or learner no longer matches its spec, or its\n"
                 "files no longer match their checksums. Exit 1 if any is. Invalid specs are named, skipped.",
                 "  acbook stale", cmd_stale)
    st.add_argument("--root", default=None, metavar="DIR", help="project root (default: this checkout)")



def _train_commands(sub) -> None:
    """run, handoff, sweep: commands that train."""
    r = _command(sub, "run", "train seeds of one variant",
                "Trains each seed into <results>/<id>/<profile>/<variant>/seed=<k>/ (CSVs, run.json, policy.pt).\n"
                "A finished seed is skipped; an interrupted one resumes from its checkpoint; a folder of\n"
                "another spec or learner is refused (--force moves it aside).",
                "  acbook run specs/sac-pendulum.yaml --seed 0\n"
                "  acbook run specs/sac-pendulum.yaml --profile short --variant fixed_alpha --seed 0 1\n"
                "  acbook run specs/sac-pendulum.yaml --set algo.actor_lr=1e-4 --seed 0 --results my-results",
                cmd_run)
    _common(r)
    r.add_argument("--variant", default=BASELINE, help="the variant (default: %(default)s)")
    r.add_argument("--no-progress", action="store_true",
                   help="no progress bar (default: a bar when stderr is a terminal)")
    r.add_argument("--approximate-resume", action="store_true",
                   help="resume an EnvPool run from its checkpoint with fresh episodes (networks, optimizer, "
                        "normalizer statistics and RNG restored; recorded in run.json)")

    h = _command(sub, "handoff", "copy a run's latest checkpoint into <run dir>/handoff/, small enough for git",
                "So that a clone on another machine resumes the run (`acbook run` reads handoff/ when there\n"
                "is no local ckpt/). Stop the run first (kill -TERM, which checkpoints).",
                "  acbook handoff specs/ppo-humanoid.yaml --profile full --seed 0", cmd_handoff)
    _spec_arg(h)
    _profile_arg(h, "full")
    h.add_argument("--variant", default=BASELINE, help="the variant (default: %(default)s)")
    h.add_argument("--seed", type=_seed, nargs="+", help="seeds to hand off (default: the profile's seeds)")
    _results_arg(h)

    s = _command(sub, "sweep", "train every variant x seed",
                "Each variant (baseline first) x each seed of the profile, as `acbook run` trains one, on\n"
                "--jobs worker processes or on Ray. Every run dir is checked before anything starts.",
                "  acbook sweep specs/sac-pendulum.yaml --profile short --jobs 2\n"
                "  acbook sweep specs/sac-pendulum.yaml --variant baseline fixed_alpha --seed 0\n"
                "  acbook sweep specs/ppo-hopper.yaml --profile full --backend ray --address auto", cmd_sweep)
    _common(s)
    s.add_argument("--variant", nargs="+", help="only these variants (default: all, baseline included)")
    s.add_argument("--jobs", type=_count, default=max(1, _cpus() // 2), metavar="N",
                   help="parallel runs (default: half this machine's CPUs, here %(default)s)")
    s.add_argument("--backend", choices=("process", "ray"), default="process", help="(default: %(default)s)")
    s.add_argument("--address", help="Ray cluster address (default: start a local instance)")



def _output_commands(sub) -> None:
    """report, verify, render: commands that make something of finished runs."""
    rep = _command(sub, "report", "execute the spec's report notebook with papermill, and write it as HTML",
                  "Runs the notebook named by the spec's `report:` on the profile's results and writes it, and\n"
                  "one offline HTML page, to <results>/<id>/<profile>/report/. Needs acbook[book].",
                  "  acbook report specs/sac-pendulum.yaml\n"
                  "  acbook report specs/sac-pendulum.yaml --profile smoke --results my-results", cmd_report)
    _spec_arg(rep)
    _profile_arg(rep, "short")
    _results_arg(rep)
    rep.add_argument("--allow-stale", action="store_true",
                     help="report stale results (another spec hash or learner), marked as such")
    rep.add_argument("--allow-outside-report", metavar="PATH", default=None,
                     help="run the spec's report notebook although it lies outside the project root; PATH must "
                          "name that notebook (a report runs its code; default: refused)")

    ver = _command(sub, "verify", "re-run committed seeds from scratch and compare them byte for byte",
                  "Re-runs K seeds of the profile in a temporary results root and compares their CSVs with\n"
                  "the committed ones (to float rounding where the CPU kernels differ). Exit 1 on a difference.",
                  "  acbook verify specs/sac-pendulum.yaml\n"
                  "  acbook verify specs/ppo-hopper.yaml --sample 2 --max-steps 20000", cmd_verify)
    _spec_arg(ver)
    _profile_arg(ver, "short")
    ver.add_argument("--sample", type=_count, default=1, metavar="K", help="how many seeds (default: %(default)s)")
    ver.add_argument("--max-steps", type=_positive_int, default=None, metavar="N",
                     help="re-run only the first N env steps of each seed and compare that prefix "
                          "(default: the whole run)")
    _results_arg(ver)

    ren = _command(sub, "render", "draw one deterministic episode of a finished run: render/clip.gif, strip.png",
                  "Acts from the seed's policy.pt (a seed made before policy files: its learner, rebuilt from\n"
                  "its final checkpoint) for one evaluation episode in MuJoCo's offscreen renderer\n"
                  "(MUJOCO_GL=egl), writing render/ into the run folder.",
                  "  acbook render specs/ppo-hopper.yaml --seed 0\n"
                  "  acbook render specs/ppo-hopper.yaml --frames 12 --size 480x360", cmd_render)
    _spec_arg(ren)
    _profile_arg(ren, "short")
    ren.add_argument("--variant", default=BASELINE, help="the variant (default: %(default)s)")
    ren.add_argument("--seed", type=_seed, default=None, help="the run's seed (default: the profile's first)")
    ren.add_argument("--frames", type=_count, default=8, metavar="N",
                     help="frames in strip.png (default: %(default)s)")
    ren.add_argument("--size", type=_size, default=(320, 240), metavar="WxH", help="frame size (default: 320x240)")
    ren.add_argument("--every", type=_count, default=None, metavar="K",
                     help="a frame every K env steps (default: about 15 per simulated second)")
    ren.add_argument("--learner", metavar="MODULE:CLASS", default=None,
                     help="rebuild a run made with this learner class (it must match the run's run.json); "
                          "without it only the spec's registered algorithm is imported (default)")
    _results_arg(ren)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="acbook", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run acbook experiments from declarative specs (specs/*.yaml; the format: specs/README.md).",
        epilog="examples:\n"
               "  acbook list                                   the specs, their profiles and variants\n"
               "  acbook validate specs/sac-pendulum.yaml       check every profile x variant\n"
               "  acbook run specs/sac-pendulum.yaml --seed 0   train one seed at the smoke profile\n"
               "  acbook COMMAND --help                         what COMMAND does, with an example and its defaults")
    p.add_argument("--version", action=_Version)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    _inspect_commands(sub)
    _train_commands(sub)
    _output_commands(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    from acbook.book.report import StaleResults
    from acbook.experiments.run import RunConflict
    from acbook.experiments.run.handoff import HandoffError
    from acbook.experiments.run.signals import Interrupted, exit_code
    from acbook.experiments.store import DamagedFile, ResultsWriteError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except SpecError as e:
        if e.errors and all(path.split(" ")[0] == SET_FLAG for path, _ in e.errors):   # bad usage, as a bad flag
            for path, msg in e.errors:
                print(f"acbook: {path}: {msg}", file=sys.stderr)
            return 2
        print(e, file=sys.stderr)
        return 1
    except (RunConflict, DamagedFile, ResultsWriteError, StaleResults, FileNotFoundError, HandoffError) as e:
        return _err(str(e))
    except OSError as e:
        where = f"{e.filename}: " if e.filename else ""
        return _err(f"{where}{e.strerror or e}")
    except RuntimeError as e:   # e.g. ray not installed
        return _err(str(e))
    except Interrupted as e:
        print(f"stopped by {signal.Signals(e.signum).name}", file=sys.stderr)
        return exit_code(e.signum)
    except KeyboardInterrupt:
        print("stopped by SIGINT", file=sys.stderr)
        return exit_code(signal.SIGINT)


if __name__ == "__main__":
    sys.exit(main())
