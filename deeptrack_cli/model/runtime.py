"""Where and in which precision the network runs: one code path for CPU and CUDA."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class Runtime:
    device: torch.device
    bf16: bool  # autocast to bfloat16 (parameters and loss stay fp32)

    def autocast(self):
        if not self.bf16:
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=torch.bfloat16)

    def describe(self) -> str:
        return f"{self.device.type} {'bf16 autocast' if self.bf16 else 'fp32'} channels_last"


def bf16_supported(device: torch.device) -> bool:
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())


def pick_runtime(precision: str = "auto", threads: int = 0) -> Runtime:
    """CUDA when present, else the CPU; bf16 where supported unless fp32 is asked for."""
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device.type == "cpu" and threads > 0:
        torch.set_num_threads(threads)
    bf16 = precision == "bf16" or (precision == "auto" and bf16_supported(device))
    return Runtime(device, bf16)


def to_input(images, runtime: Runtime) -> torch.Tensor:
    """(N, H, W, 3) uint8 numpy -> NCHW tensor in channels_last memory on the device."""
    tensor = torch.from_numpy(images).permute(0, 3, 1, 2)  # a view: NHWC memory is channels_last
    return tensor.to(runtime.device, non_blocking=True).contiguous(memory_format=torch.channels_last)
