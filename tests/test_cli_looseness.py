"""Issue 24, probe 10: the CLI's loose ends, each through the real command (python -m acbook).

A seed another process holds is `busy`, not failed; finished seeds on a read-only results root are
skipped; whole-number flags name themselves; typos of a profile or variant get a suggestion; a
dangling symlink as the results root is named as one; the NaN hint says what a rerun does; a number
too large for a float names its field."""

import os
import shutil
import subprocess
import sys

from pathlib import Path

import pytest

from acbook.experiments.run import lock_path, run_seed

from conftest import FAKE
from inproc import run_cli
from killing import cli_env, start
from test_runner import SPEC, smoke, write_spec


def cli(*args, **env):
    """``acbook ARGS`` through the CLI's entry point in this process: (exit status, stdout, stderr)."""
    p = run_cli(*args, cwd=Path.cwd(), env=env)
    return p.returncode, p.stdout, p.stderr


def finished(tmp_path, seeds=(0, 1)):
    spec_path = write_spec(tmp_path)
    results = tmp_path / "results"
    for seed in seeds:
        assert run_seed(smoke(), seed, profile="smoke", results=results, learner=FAKE).status == "finished"
    return spec_path, results, results / "fake-test" / "smoke" / "baseline"


def test_a_seed_held_by_another_process_is_busy_not_failed(tmp_path):
    spec_path = write_spec(tmp_path, dict(SPEC, seeds=[0, 1]))
    results = tmp_path / "results"
    held = results / "fake-test" / "smoke" / "baseline" / "seed=1"
    lock = lock_path(held)
    lock.parent.mkdir(parents=True)
    holder = subprocess.Popen([sys.executable, "-c", "import fcntl, sys, time; f = open(sys.argv[1], 'w'); "
                               "fcntl.flock(f, fcntl.LOCK_EX); f.write('4242\\n'); f.flush(); "
                               "print('held', flush=True); "
                               "time.sleep(120)", str(lock)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        rc, out, err = cli("sweep", spec_path, "--variant", "baseline", "--jobs", "1", "--results", results,
                           "--learner", FAKE)
    finally:
        holder.kill()
        holder.wait()
    assert rc == 1 and "Traceback" not in err
    assert "2 runs: 1 busy, 1 finished" in out   # before: 1 failed, named under "to rerun"
    assert "to rerun" not in err
    assert f"busy (another process is running them; the same command skips or resumes them once it ends): " \
           f"{held}" in err
    assert f"busy  {held}  {held} is busy: process 4242 is running it" in err


def _read_only(results):
    """A command prefix that runs with `results` read-only: a read-only bind mount where this user
    may make one (root ignores permission bits), the folders' write bits off otherwise."""
    if os.geteuid() != 0:
        for d, _, _ in os.walk(results):
            os.chmod(d, 0o555)
        return []
    if shutil.which("unshare") is None or subprocess.run(
            ["unshare", "-m", "sh", "-c", f"mount --bind {results} {results} && "
             f"mount -o remount,ro,bind {results} {results}"], capture_output=True).returncode:
        pytest.skip("root, and no read-only bind mount here")
    return ["unshare", "-m", "sh", "-c", f'mount --bind {results} {results} && '
            f'mount -o remount,ro,bind {results} {results} && exec "$@"', "sh"]


def test_finished_seeds_on_a_read_only_root_are_skipped(tmp_path):
    spec_path, results, base = finished(tmp_path)
    shutil.rmtree(base / "ckpt")                 # no lock files there yet: a fresh clone's results
    prefix = _read_only(results)

    def run(*seeds):
        return subprocess.run(prefix + [sys.executable, "-m", "acbook", "run", str(spec_path), "--seed", *seeds,
                                        "--results", str(results), "--learner", FAKE, "--no-progress"],
                              env=cli_env(), capture_output=True, text=True, timeout=120, cwd=tmp_path)
    try:
        done = run("0", "1")
        assert done.returncode == 0, done.stderr     # before: "cannot write .../ckpt/lock: not writable"
        assert [line.split()[0] for line in done.stdout.splitlines()] == ["skipped", "skipped"]
        new = run("2")
        assert new.returncode == 1 and "Traceback" not in new.stderr
        assert new.stderr.startswith(f"acbook: cannot write {base / 'ckpt' / 'seed=2.lock'}: the results folder "
                                     "is not writable"), new.stderr
    finally:
        for d, _, _ in os.walk(results):
            os.chmod(d, 0o755)


SLOW = pytest.mark.slow   # the same argparse type as the fast cases


@pytest.mark.parametrize("command, flag, value", [
    ("sweep", "--jobs", "0"), pytest.param("sweep", "--jobs", "-3", marks=SLOW),
    pytest.param("sweep", "--jobs", "two", marks=SLOW), pytest.param("verify", "--sample", "0", marks=SLOW),
    pytest.param("verify", "--sample", "-2", marks=SLOW), ("verify", "--sample", "-1")])
def test_whole_number_flags_name_themselves(tmp_path, command, flag, value):
    spec_path = write_spec(tmp_path)
    rc, out, err = cli(command, spec_path, flag, value, "--results", tmp_path / "results")
    assert rc == 2 and "Traceback" not in err   # before: --jobs 0/-3 ran as 1 job, --sample -1 verified a seed
    assert err.splitlines()[-1] == f"acbook {command}: error: argument {flag}: expected a whole number >= 1, " \
                                   f"got {value!r}"
    assert not (tmp_path / "results").exists()


def test_more_jobs_than_cpus_is_a_warning(tmp_path):
    spec_path = write_spec(tmp_path)
    cpus = len(os.sched_getaffinity(0))
    rc, out, err = cli("sweep", spec_path, "--jobs", cpus + 1, "--seed", "0", "--variant", "baseline",
                       "--results", tmp_path / "results", "--learner", FAKE)
    assert rc == 0, err
    assert err.splitlines()[0] == (f"warning: --jobs {cpus + 1} is more than the {cpus} CPUs this process may use; "
                                   "the runs will share them (each seed is as fast with fewer jobs)")
    assert "1 runs: 1 finished" in out


@pytest.mark.parametrize("flag, typo, hint, valid", [
    ("--profile", "smok", "smoke", "smoke, short, full"), ("--variant", "fats", "fast", "baseline, fast")])
def test_a_profile_or_variant_typo_gets_a_suggestion(tmp_path, flag, typo, hint, valid):
    spec_path = write_spec(tmp_path)
    rc, out, err = cli("run", spec_path, flag, typo, "--results", tmp_path / "results", "--learner", FAKE)
    assert rc == 1 and "Traceback" not in err
    what = flag[2:]
    assert err == (f"1 error in {spec_path}:\n  {what}: unknown {what} {typo!r} (did you mean {hint!r}?); "
                   f"valid: {valid}\n")
    assert not (tmp_path / "results").exists()


def test_a_dangling_symlink_as_the_results_root_is_named_as_one(tmp_path):
    spec_path = write_spec(tmp_path)
    results = tmp_path / "results"
    results.symlink_to(tmp_path / "gone" / "results")
    rc, out, err = cli("run", spec_path, "--seed", "0", "--results", results, "--learner", FAKE, "--no-progress")
    assert rc == 1 and "Traceback" not in err   # before: "a part of the results path is a file, not a folder"
    assert err == (f"acbook: cannot write {results}/fake-test/smoke/baseline/ckpt/seed=0.lock: {results} is a "
                   f"symbolic link to {tmp_path / 'gone' / 'results'}, which does not exist\n")


def test_after_a_nan_failure_the_hint_says_what_a_rerun_does(tmp_path):
    spec_path = write_spec(tmp_path)
    results = tmp_path / "results"
    seed0 = results / "fake-test" / "smoke" / "baseline" / "seed=0"
    args = ("run", spec_path, "--seed", "0", "--results", results, "--learner", FAKE, "--no-progress")
    hint = ("hint: a non-finite loss recurs: the same command resumes from the last good checkpoint and fails there "
            "again; change the spec (a smaller learning rate, say) and rerun with --force, which moves the failed "
            "run aside")
    for attempt in range(2):   # the hint's first claim: unchanged, it fails again, at the same update
        rc, out, err = cli(*args, ACBOOK_FAKE_NAN_AT="12")
        assert rc == 1 and "Traceback" not in err
        assert err.splitlines() == [f"failed    {seed0}: update 12: critic loss is nan (last good checkpoint kept)",
                                    hint], err
    write_spec(tmp_path, dict(SPEC, algo=dict(SPEC["algo"], actor_lr=0.005)))
    rc, out, err = cli(*args)
    assert rc == 1 and "use --force" in err      # its second: a changed spec needs --force
    rc, out, err = cli(*args, "--force")
    assert rc == 0, err
    assert f"moved {seed0} aside to {seed0}.old-" in err and out.startswith(f"finished  {seed0}")


def test_a_number_too_large_for_float32_names_its_field(tmp_path):
    spec_path = write_spec(tmp_path, dict(SPEC, algo=dict(SPEC["algo"], actor_lr=1e300),
                                          variants={"huge": {"algo.critic_lr": "1e300"}}))
    rc, out, err = cli("validate", spec_path)
    assert rc == 1 and "Traceback" not in err   # before: "cannot be converted to float without overflow"
    big = "1e+300 is too large: the learners compute in float32, whose largest number is 3.4e+38"
    assert err == f"1 error in {spec_path}:\n  algo.actor_lr: {big}\n"
    spec_path = write_spec(tmp_path, dict(SPEC, variants={"huge": {"algo.critic_lr": "1e300"}}))
    rc, out, err = cli("run", spec_path, "--variant", "huge", "--results", tmp_path / "results", "--learner", FAKE)
    assert rc == 1 and "Traceback" not in err
    assert err == f"1 error in {spec_path}:\n  variants.huge.algo.critic_lr: {big}\n"
