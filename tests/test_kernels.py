"""acbook.kernels: the CPU kernels a run records, and the note on emulated bfloat16."""

from pathlib import Path
from types import SimpleNamespace as NS

import pytest
import torch

from acbook import kernels
from acbook.experiments.store.verify import rounding_horizon


def test_cpu_kernels_name_torchs_capability():
    k = kernels.cpu_kernels()
    assert k["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert isinstance(k["bfloat16_native"], bool)


def test_bfloat16_is_noted_only_where_it_is_emulated(monkeypatch):
    monkeypatch.setattr(kernels, "native_bfloat16", lambda: False)
    assert kernels.emulation_note("bfloat16").startswith("algo.hidden_dtype: bfloat16 on a CPU without native")
    assert kernels.emulation_note("float32") is None
    monkeypatch.setattr(kernels, "native_bfloat16", lambda: True)
    assert kernels.emulation_note("bfloat16") is None


def test_acbook_run_says_so_before_it_starts(monkeypatch, tmp_path, capsys):
    from acbook.cli import main

    monkeypatch.setattr(kernels, "native_bfloat16", lambda: False)
    spec = (Path(__file__).parents[1] / "specs" / "sac-humanoid.yaml").read_text()
    (tmp_path / "specs").mkdir()
    (tmp_path / "specs" / "sac-humanoid.yaml").write_text(spec)
    monkeypatch.setenv("ACBOOK_ROOT", str(tmp_path))
    assert main(["run", str(tmp_path / "specs" / "sac-humanoid.yaml"), "--profile", "smoke", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "note: algo.hidden_dtype: bfloat16 on a CPU without native bfloat16 matmuls" in err
    assert "This spec's float32 runs: --variant float32." in err   # specs/sac-humanoid.yaml's variant


def test_the_rounding_horizon_is_the_first_update_or_the_random_steps(tmp_path):
    (tmp_path / "updates.csv").write_text("update,env_step\n1,2048\n2,4096\n")
    assert rounding_horizon(NS(algo=NS(name="ppo")), tmp_path) == 2048
    assert rounding_horizon(NS(algo=NS(name="sac", learning_starts=5000)), tmp_path) == 5000
