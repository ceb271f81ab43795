"""Which CPU kernels torch runs on this machine, and what that means for bit-exact reruns.

PyTorch picks its vectorized kernels (ATen's ``AVX2``, ``AVX512``, ...) and its BLAS code path by
the CPU it finds. Two CPUs with different kernels sum in different orders, so the same seed gives
results that agree to float rounding (about 1e-7 relative at first) but not bit for bit; in a
chaotic control task the difference then grows until the runs part. Every run records
:func:`cpu_kernels` (``run.json``: ``provenance.machine.kernels``) and ``acbook verify`` compares
byte for byte only where they match. See specs/README.md.

bfloat16 matmuls are fast only on CPUs with native support (AMX or AVX512-BF16); elsewhere torch
emulates them, many times slower than float32: ``acbook run`` and ``acbook sweep`` print
:func:`emulation_note` before they start such a run.
"""

from __future__ import annotations

import functools

import torch

__all__ = ["cpu_kernels", "emulation_note", "native_bfloat16"]


@functools.cache
def native_bfloat16() -> bool:
    """True where this CPU multiplies bfloat16 matrices natively (AMX tiles or AVX512-BF16)."""
    cpu = torch.cpu
    return bool(cpu._is_amx_tile_supported() or cpu._is_avx512_bf16_supported())


@functools.cache
def cpu_kernels() -> dict:
    """``{"cpu_capability": "AVX2" | "AVX512" | ..., "bfloat16_native": bool}`` for this machine."""
    return {"cpu_capability": torch.backends.cpu.get_cpu_capability(), "bfloat16_native": native_bfloat16()}


def emulation_note(hidden_dtype: str) -> str | None:
    """What to tell whoever starts a run with ``algo.hidden_dtype`` here; None: nothing."""
    if hidden_dtype != "bfloat16" or native_bfloat16():
        return None
    return (f"algo.hidden_dtype: bfloat16 on a CPU without native bfloat16 matmuls (no AMX or AVX512-BF16; "
            f"kernels {torch.backends.cpu.get_cpu_capability()}): torch emulates them, many times slower than "
            "float32. A variant with algo.hidden_dtype: float32 runs fast here (its results differ from "
            "bfloat16 runs).")
