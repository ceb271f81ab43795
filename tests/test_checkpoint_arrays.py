"""Checkpoints that scale: a learner's large arrays go to their own files and come back in place.

A 100k x 348 float32 buffer (139 MB) round-trips through the runner in real processes: the first
stops itself with SIGTERM after a checkpoint, the second resumes; each reports its peak RSS
(ru_maxrss) above its RSS before the learner existed. Holding two copies of the buffer at any
moment would put that growth near 2x the buffer's bytes.
"""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

from acbook.experiments.run import checkpoint
from acbook.experiments.store import DamagedFile

import buffer_learner
from killing import cli_env
from test_runner import SPEC, write_spec

LEARNER = "buffer_learner:BufferLearner"
BUFFER_BYTES = buffer_learner.ROWS * buffer_learner.WIDTH * 4
SPEC_BUF = dict(SPEC, train={"total_steps": 200, "checkpoint_every": 4, "log_every": 2})  # 20 updates

RUN = textwrap.dedent("""
    import json, resource, sys
    import torch
    torch.set_num_threads(1)
    from acbook.experiments.run import run_seed, signals
    from acbook.experiments.spec import load_spec, resolve
    import buffer_learner  # noqa: F401  (imported before the baseline is taken)
    spec_path, results = sys.argv[1:3]
    spec = resolve(load_spec(spec_path), "short")
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with signals.stop_on_signals():
        r = run_seed(spec, 0, profile="short", results=results, learner="buffer_learner:BufferLearner")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"status": r.status, "resumed_from": r.resumed_from, "growth_kib": peak - base}))
""")


def run_in_process(tmp_path, spec_path, results, **env) -> dict:
    out = subprocess.run([sys.executable, "-c", RUN, str(spec_path), str(results)], capture_output=True,
                         text=True, env=cli_env(**env), timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow   # a memory peak: a 139 MB buffer through two runner processes
def test_a_100k_row_buffer_round_trips_through_the_runner_with_one_copy_in_memory(tmp_path):
    spec_path = write_spec(tmp_path, SPEC_BUF)
    results = tmp_path / "results"
    first = run_in_process(tmp_path, spec_path, results, ACBOOK_BUFFER_STOP_AT="9")
    assert first["status"] == "interrupted"     # checkpointed at update 9, buffer 90% written
    d = results / "fake-test" / "short" / "baseline" / "seed=0"
    state = torch.load(d / "ckpt" / "last.pt", weights_only=False)
    assert state["updates"] == 9 and state["learner"]["pos"] == 90_000
    assert "buffer" not in state["learner"]      # the small state holds no large tensor
    npy = d / "ckpt" / state["arrays"]["dir"] / "buffer.npy"
    assert np.load(npy, mmap_mode="r").shape == (100_000, 348)

    digest_resumed, digest_clean = tmp_path / "resumed.sha", tmp_path / "clean.sha"
    second = run_in_process(tmp_path, spec_path, results, ACBOOK_BUFFER_DIGEST=str(digest_resumed))
    assert second["status"] == "finished" and second["resumed_from"] == 9
    clean = run_in_process(tmp_path, spec_path, tmp_path / "clean", ACBOOK_BUFFER_DIGEST=str(digest_clean))
    assert digest_resumed.read_text() == digest_clean.read_text()   # restored bit for bit

    for name, r in (("first (fill + save)", first), ("second (restore + save)", second), ("clean", clean)):
        ratio = r["growth_kib"] * 1024 / BUFFER_BYTES
        print(f"peak RSS growth, {name}: {r['growth_kib'] / 1024:.1f} MiB = {ratio:.2f} x the buffer")
        assert ratio < 1.5, f"{name}: peak RSS grew by {ratio:.2f} x the buffer's bytes"
    assert len(list((d / "ckpt").glob("arrays-*"))) == 1          # older array folders removed


class Holder:
    updates = 3

    def __init__(self, n=1000):
        self.buf = torch.arange(n * 4, dtype=torch.float32).reshape(n, 4)
        self.small = {"k": 1}

    def arrays(self):
        return {"buf": self.buf}

    def state_dict(self):
        return self.small

    def load_state_dict(self, d):
        self.small = d


def test_a_truncated_array_file_is_named(tmp_path):
    h = Holder()
    checkpoint.save(tmp_path, h, {"x": 1})
    state = checkpoint.load(tmp_path)
    npy = tmp_path / state["arrays"]["dir"] / "buf.npy"
    fresh = Holder()
    fresh.buf.zero_()
    checkpoint.restore(tmp_path, state, fresh)
    assert torch.equal(fresh.buf, h.buf) and fresh.small == {"k": 1}
    npy.write_bytes(npy.read_bytes()[:-100])
    with pytest.raises(DamagedFile, match=rf"{npy} is truncated \(15900 of 16000 bytes\)"):
        checkpoint.restore(tmp_path, state, Holder())
    with pytest.raises(DamagedFile, match=r"buf.npy: holds torch.float32 \[1000, 4\], the learner's tensor is "
                                          r"torch.float32 \[10, 4\]"):
        checkpoint.restore(tmp_path, state, Holder(10))


def test_a_kill_between_the_array_folder_and_last_pt_keeps_the_last_good_checkpoint(tmp_path):
    h = Holder()
    checkpoint.save(tmp_path, h, {})
    good = checkpoint.load(tmp_path)["arrays"]["dir"]
    (tmp_path / "arrays-00000004-abcdef").mkdir()            # a newer folder last.pt never named
    (tmp_path / ".arrays-00000005-123456.tmp").mkdir()       # one still being written
    state = checkpoint.load(tmp_path)
    assert state["arrays"]["dir"] == good
    checkpoint.clean(tmp_path, state)
    assert sorted(p.name for p in tmp_path.glob("arrays-*")) == [good]
