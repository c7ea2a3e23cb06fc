"""Per-device settings of the learner: TF32 and cuDNN autotuning on CUDA, and the opt-in ``torch.compile``.

On a CPU nothing here changes anything, so CPU runs keep their exact numbers. On CUDA, TF32 matmuls and
convolutions are allowed (10-bit mantissa products, fp32 accumulation: the usual setting for RL training;
mixed precision is not used) and cuDNN picks the fastest convolution algorithm for each shape, which the
update repeats thousands of times. GPU runs are not bitwise reproducible anyway (atomic adds in the
convolution backward), so neither setting costs a property the project has.

``torch.compile`` stays off unless asked for: it has not been measured to help here (no GPU was lent when
this was written; ``benchmarks/bench_gpu.py --compile`` measures it), and compiling costs a minute at start.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch
from torch import nn

COMPILE_MODES = ("default", "reduce-overhead", "max-autotune", "max-autotune-no-cudagraphs")


def configure_device(device: torch.device, tf32: bool = True) -> None:
    if device.type != "cuda":
        return
    torch.backends.cuda.matmul.allow_tf32 = tf32
    torch.backends.cudnn.allow_tf32 = tf32
    torch.backends.cudnn.benchmark = True


def compile_modules(modules: Iterable[nn.Module], mode: str | None) -> None:
    """Compile each module's forward in place (state_dict keys stay as they are); ``None`` leaves them eager."""
    if mode is None:
        return
    if mode not in COMPILE_MODES:
        raise ValueError(f"unknown torch.compile mode {mode!r}; use one of {', '.join(COMPILE_MODES)}")
    seen: set[int] = set()
    for module in modules:
        if id(module) not in seen:
            seen.add(id(module))
            module.compile(mode=mode)
