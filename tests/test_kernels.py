"""acbook.kernels: the CPU kernels a run records, and the warning for emulated bfloat16."""

import warnings
from types import SimpleNamespace as NS

import pytest
import torch

from acbook import kernels
from acbook.experiments.verify import rounding_horizon


def test_cpu_kernels_name_torchs_capability():
    k = kernels.cpu_kernels()
    assert k["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert isinstance(k["bfloat16_native"], bool)


def test_bfloat16_warns_only_where_it_is_emulated(monkeypatch):
    monkeypatch.setattr(kernels, "native_bfloat16", lambda: False)
    with pytest.warns(RuntimeWarning, match=r"algo.hidden_dtype: bfloat16 on a CPU without native bfloat16"):
        kernels.warn_if_emulated(torch.bfloat16, "algo.hidden_dtype")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        kernels.warn_if_emulated(torch.float32, "algo.hidden_dtype")    # float32: nothing to say
        monkeypatch.setattr(kernels, "native_bfloat16", lambda: True)
        kernels.warn_if_emulated(torch.bfloat16, "algo.hidden_dtype")   # native: nothing to say


def test_the_rounding_horizon_is_the_first_update_or_the_random_steps(tmp_path):
    (tmp_path / "updates.csv").write_text("update,env_step\n1,2048\n2,4096\n")
    assert rounding_horizon(NS(algo=NS(name="ppo")), tmp_path) == 2048
    assert rounding_horizon(NS(algo=NS(name="sac", learning_starts=5000)), tmp_path) == 5000
