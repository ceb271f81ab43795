"""The `acbook` command run inside the test's own process: `acbook.cli.main(argv)` in a given working
directory and environment, its stdout and stderr captured, its exit status returned as a subprocess's
would be. It answers the CLI tests without paying a Python start and the torch import per command;
the tests that signal or kill a process, and one `python -m acbook` test, still start a real one
(`killing.py`)."""

import contextlib
import io
import os
import subprocess
from pathlib import Path

from acbook.cli import main


@contextlib.contextmanager
def _environment(cwd: Path, env: dict[str, str | None]):
    """Work in ``cwd`` with ``env`` set (None removes a variable), then put both back."""
    old_cwd, old_env = Path.cwd(), dict(os.environ)
    os.chdir(cwd)
    for k, v in env.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = str(v)
    try:
        yield
    finally:
        os.chdir(old_cwd)
        os.environ.clear()
        os.environ.update(old_env)


def run_cli(*args, cwd: Path, env: dict[str, str | None] | None = None) -> subprocess.CompletedProcess:
    """``acbook ARGS`` in ``cwd``: returncode, stdout and stderr as text. An exception the CLI lets
    through (a traceback, for a user) is raised here and fails the test."""
    argv = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    # help text wraps at $COLUMNS: 80, as in a subprocess with no terminal
    with _environment(cwd, {"COLUMNS": "80", "ACBOOK_FAKE_SLEEP": "0", **(env or {})}), \
            contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as e:   # argparse: --help, --version, a bad flag (its message already on stderr)
            code = 0 if e.code is None else e.code
    return subprocess.CompletedProcess(["acbook", *argv], code, out.getvalue(), err.getvalue())
