"""What this CPU can do in bf16, read from the kernel's CPU flags (torch only to ask whether there is CUDA).

bf16 autocast pays off only where the CPU computes bf16 natively. Without AMX-BF16 or AVX512-BF16
it is emulated and measured 2.4× slower than fp32 in training (docs/training.md); inference uses
bf16 only with AMX, where it was measured faster (docs/models.md).
"""

from __future__ import annotations

CPUINFO = "/proc/cpuinfo"


def cpu_flags(cpuinfo: str = CPUINFO) -> frozenset[str] | None:
    """The first CPU's flags, or None when they cannot be read (not Linux, no /proc)."""
    try:
        with open(cpuinfo) as f:
            line = next((line for line in f if line.startswith("flags")), None)
    except OSError:
        return None
    if line is None:
        return None
    return frozenset(line.partition(":")[2].split())


def has_native_bf16(cpuinfo: str = CPUINFO) -> bool:
    """AMX-BF16 or AVX512-BF16: bf16 training is worth it. Unknown flags count as yes (keep the preset's choice)."""
    flags = cpu_flags(cpuinfo)
    return True if flags is None else bool({"amx_bf16", "avx512_bf16"} & flags)


def has_amx_bf16(cpuinfo: str = CPUINFO) -> bool:
    """AMX-BF16: bf16 inference is faster than fp32. Unknown flags count as no."""
    flags = cpu_flags(cpuinfo)
    return flags is not None and "amx_bf16" in flags


EMULATED_BF16 = ("this CPU has neither AMX-BF16 nor AVX512-BF16, so bf16 autocast is emulated and slower than "
                 "fp32 (docs/training.md)")
"""Why training turns the preset's bf16 off here (``stereonav train`` and ``stereonav reproduce`` say it)."""


def bf16_emulated_in_training(device: str = "auto") -> bool:
    """Training on ``device`` (``cpu``, ``cuda``, or ``auto``: CUDA when there is one) would emulate bf16."""
    if device == "cuda":
        return False
    if device != "cpu":
        import torch  # only here: the rest of this module reads /proc alone

        if torch.cuda.is_available():
            return False
    return not has_native_bf16()
