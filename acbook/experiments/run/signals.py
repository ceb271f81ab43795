"""SIGINT and SIGTERM as a request to stop: the runner checkpoints at the next update and stops.

The first signal sets a flag that the training loop reads after each update; the same signal a
second time interrupts at once (the last good checkpoint is kept). A different one only repeats the
request: so the SIGTERM a sweep's driver passes on to a worker that Ctrl-C (SIGINT to the whole
process group) already reached does not cut that worker's checkpoint short. Exit codes follow the shell: 128 + signal
(130 for SIGINT, 143 for SIGTERM). See specs/README.md.
"""

from __future__ import annotations

import signal
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_received: list[int] = []


class Interrupted(BaseException):
    """A second signal arrived: stop now. A BaseException, so `except Exception` lets it pass."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


def requested() -> int | None:
    """The first stop signal received, or None."""
    return _received[0] if _received else None


def exit_code(signum: int | None) -> int:
    return 128 + int(signum) if signum else 1


def _handle(signum, frame) -> None:
    again = signum in _received  # the same signal twice (Ctrl-C, Ctrl-C) means: stop at once
    _received.append(signum)
    if again:
        raise Interrupted(signum)


@contextmanager
def stop_on_signals():
    """Within this block SIGINT/SIGTERM request a stop instead of killing the process."""
    old = {s: signal.getsignal(s) for s in SIGNALS}
    _received.clear()
    for s in SIGNALS:
        signal.signal(s, _handle)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def install_in_worker() -> None:
    """In a sweep worker: the same flag, for the rest of the process's life."""
    _received.clear()
    for s in SIGNALS:
        signal.signal(s, _handle)
