"""`acbook run --force` against a run of the same seed, through the real command: the lock covers the
move aside, lives beside the seed folder (so the move does not take it along), and a runner whose
folder is moved away under it stops without writing into whatever takes its place.

The race (issue 24, probe 2): `--force` checked the folder under the lock, released it, and only then
moved the folder aside; a run of the old spec that took the lock in that gap kept writing by path
into the new folder, interleaving rows of two runs under one header. The pause is injected into
`--force`'s move by a sitecustomize that only these tests put on the import path."""

import os
import subprocess
import sys
from pathlib import Path

from acbook.experiments.run import run_seed
from acbook.experiments.spec import load_spec, resolve
from acbook.experiments.store import _read_raw, read_json, integrity

from conftest import FAKE
from killing import TESTS, wait_until
from test_runner import SPEC, csvs, write_spec

LONG = dict(SPEC, train={"total_steps": 600, "checkpoint_every": 7, "log_every": 3}, seeds=[0])
EDITED = dict(LONG, algo=dict(LONG["algo"], actor_lr=0.02))   # another spec hash, the same id

# Wraps runner._move_aside: says it has begun (a file), then waits for the test's go-ahead (another).
HOOK = '''
import os, time
if os.environ.get("ACBOOK_TEST_MOVE_PAUSED"):
    import acbook.experiments.run as runner
    move = runner._move_aside
    def paused(run_dir):
        open(os.environ["ACBOOK_TEST_MOVE_PAUSED"], "w").close()
        deadline = time.time() + 120
        while not os.path.exists(os.environ["ACBOOK_TEST_MOVE_GO"]) and time.time() < deadline:
            time.sleep(0.02)
        return move(run_dir)
    runner._move_aside = paused
'''


def acbook(tmp_path: Path, *args, sleep: str = "0", **env) -> subprocess.Popen:
    hook = tmp_path / "hook"
    hook.mkdir(exist_ok=True)
    (hook / "sitecustomize.py").write_text(HOOK)
    path = os.pathsep.join([str(hook), str(TESTS), os.environ.get("PYTHONPATH", "")])
    return subprocess.Popen([sys.executable, "-m", "acbook", *map(str, args)], text=True, start_new_session=True,
                            env=dict(os.environ, PYTHONPATH=path, ACBOOK_FAKE_SLEEP=sleep, **env),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)


def rows_well_formed(path: Path) -> bool:
    header, rows = _read_raw(path)
    return all(len(r) == len(header) for r in rows)


def test_force_holds_the_lock_while_it_moves_the_old_run_aside(tmp_path):
    old_spec = write_spec(tmp_path / "old", LONG)
    new_spec = write_spec(tmp_path / "new", EDITED)
    results = tmp_path / "results"
    seed0 = results / "fake-test" / "short" / "baseline" / "seed=0"
    first = run_seed(resolve(load_spec(old_spec), "short"), 0, profile="short", results=results, learner=FAKE,
                     stop_at=200)   # the old spec's run, interrupted with a checkpoint: a plain rerun resumes it
    assert first.status == "interrupted"

    paused, go = tmp_path / "paused", tmp_path / "go"
    forced = acbook(tmp_path, "run", new_spec, "--profile", "short", "--seed", "0", "--results", results,
                    "--learner", FAKE, "--no-progress", "--force",
                    ACBOOK_TEST_MOVE_PAUSED=str(paused), ACBOOK_TEST_MOVE_GO=str(go))
    wait_until(forced, paused.exists)   # --force has checked the folder and is about to move it
    resumed = acbook(tmp_path, "run", old_spec, "--profile", "short", "--seed", "0", "--results", results,
                     "--learner", FAKE, "--no-progress", sleep="0.01")
    out, err = resumed.communicate(timeout=120)
    go.touch()
    f_out, f_err = forced.communicate(timeout=120)

    assert resumed.returncode == 1, err    # before: rc 0, resumed into the folder --force then moved away
    assert err == f"acbook: {seed0} is busy: process {forced.pid} is running it (its lock: " \
                  f"{seed0.parent / 'ckpt' / 'seed=0.lock'})\n"
    assert forced.returncode == 0, f_err
    assert "Traceback" not in f_err and f"moved {seed0} aside to {seed0}.old-" in f_err

    info = read_json(seed0 / "run.json")
    new = resolve(load_spec(new_spec), "short")
    assert info["status"] == "finished" and info["spec_hash"] == new.content_hash()
    assert integrity.damage(seed0, info) is None
    assert all(rows_well_formed(seed0 / f"{k}.csv") for k in ("episodes", "evals", "updates"))
    clean = run_seed(new, 0, profile="short", results=tmp_path / "clean", learner=FAKE)
    assert csvs(seed0) == csvs(Path(clean.run_dir))   # not one row of the old spec's run in it
    (aside,) = seed0.parent.glob("seed=0.old-*")
    assert read_json(aside / "run.json")["status"] == "interrupted"   # as it was: not `running` forever


def test_a_run_whose_folder_is_moved_away_under_it_stops_and_writes_nothing_more(tmp_path):
    spec = write_spec(tmp_path, dict(LONG, train=dict(LONG["train"], total_steps=6000)))
    results = tmp_path / "results"
    seed0 = results / "fake-test" / "short" / "baseline" / "seed=0"
    proc = acbook(tmp_path, "run", spec, "--profile", "short", "--seed", "0", "--results", results,
                  "--learner", FAKE, "--no-progress", sleep="0.02")
    wait_until(proc, lambda: (seed0 / "updates.csv").exists() and len(_read_raw(seed0 / "updates.csv")[1]) >= 3)
    away = seed0.with_name("elsewhere")
    os.rename(seed0, away)               # not acbook (it holds the lock): a user's mv, an older acbook
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    assert err == (f"acbook: {seed0} was moved or replaced while this process ran it (not by acbook, which holds "
                   "the seed's lock); it stopped and wrote nothing more there\n")
    assert not seed0.exists()            # no new folder, no stray CSV at the old path
    assert read_json(away / "run.json")["status"] == "running"   # its last state, untouched after the move
