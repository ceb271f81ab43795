"""Start `acbook run` in a real process and SIGKILL it once a checkpoint has rows past it (resume tests)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent


def run_and_kill(args, ready, *, sleep: str, poll: float, deadline_s: float = 120) -> None:
    """Run ``python -m acbook run ARGS`` with the test learners importable; kill it when ``ready()``."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]),
               ACBOOK_FAKE_SLEEP=sleep)
    proc = subprocess.Popen([sys.executable, "-m", "acbook", "run", *map(str, args)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.time() + deadline_s
    try:
        while time.time() < deadline:
            if proc.poll() is not None:
                pytest.fail(f"the run ended before it could be killed:\n{proc.stdout.read().decode()}")
            if ready():
                break
            time.sleep(poll)
        else:
            pytest.fail("no checkpoint within the deadline")
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
