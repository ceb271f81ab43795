"""A process per seed, at most `jobs` at a time: a dead worker fails only its own seed, and a
stop signal reaches every worker. See specs/README.md.

Each job runs in its own child of a forkserver (torch preloaded). The driver hands out jobs while
no stop was requested; on SIGINT/SIGTERM it starts nothing new, passes SIGTERM to the running
workers (which checkpoint and return `interrupted`), and waits for them all before returning, so
no process is left behind.
"""

from __future__ import annotations

import os
import signal
import time
from multiprocessing import connection, get_context
from typing import Callable

from acbook.experiments.run import RunResult, signals

GRACE_S = 60.0    # how long interrupted workers may take to checkpoint before they are killed


def _context():
    """forkserver with torch preloaded: workers start without re-importing torch, and none
    is forked from a parent whose thread pools are already running (spawn where unavailable)."""
    import multiprocessing

    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = get_context("forkserver")
        ctx.set_forkserver_preload(["torch", "acbook.experiments.run", "acbook.experiments.sweep"])
        return ctx
    return get_context("spawn")


def _child(send, fn, args) -> None:
    signals.install_in_worker()
    _die_with_parent()
    try:
        result = fn(*args)
    except signals.Interrupted:
        result = RunResult("", "interrupted")
    send.send(result)
    send.close()


def _die_with_parent() -> None:
    """Linux: SIGTERM this worker when its parent (the forkserver, which lives as long as the
    driver) exits, so a driver killed with SIGKILL leaves no worker training on."""
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def run_pool(fn: Callable[..., RunResult], jobs: list[tuple], workers: int,
             on_done: Callable[[int, RunResult], None], on_dead: Callable[[int, str], RunResult]) -> list[RunResult | None]:
    """Run `fn(*jobs[i])` in at most `workers` processes. Jobs never started stay None."""
    ctx = _context()
    out: list[RunResult | None] = [None] * len(jobs)
    todo = list(range(len(jobs)))
    running: dict[int, tuple] = {}           # job index -> (process, receiving end)
    forwarded, deadline = False, None
    while todo or running:
        stop = signals.requested()
        while todo and len(running) < workers and not stop:
            i = todo.pop(0)
            recv, send = ctx.Pipe(duplex=False)
            p = ctx.Process(target=_child, args=(send, fn, jobs[i]), daemon=True)
            p.start()
            send.close()
            running[i] = (p, recv)
        if stop and not forwarded:
            for p, _ in running.values():
                _signal(p, signal.SIGTERM)
            forwarded, deadline = True, time.monotonic() + GRACE_S
        if not running:
            break
        if deadline is not None and time.monotonic() > deadline:
            for p, _ in running.values():
                _signal(p, signal.SIGKILL)
        try:
            ready = connection.wait([r for _, r in running.values()], timeout=0.2)
        except signals.Interrupted:   # a second signal: the loop forwards SIGKILL next
            deadline = time.monotonic()
            continue
        for i, (p, recv) in list(running.items()):
            if recv not in ready:
                continue
            try:
                out[i] = recv.recv()
            except (EOFError, OSError):
                p.join()
                out[i] = on_dead(i, _death(p.exitcode))
            else:
                p.join()
            recv.close()
            del running[i]
            on_done(i, out[i])
    return out


def _signal(p, sig) -> None:
    try:
        os.kill(p.pid, sig)
    except ProcessLookupError:
        pass


def _death(code: int | None) -> str:
    if code is not None and code < 0:
        return f"the worker process died ({signal.Signals(-code).name})"
    return f"the worker process exited with code {code} before reporting a result"
