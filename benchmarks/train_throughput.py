"""Training pairs/s (fp32 against bf16 autocast + channels_last) and inference ms/pair at batch 1.

    python benchmarks/train_throughput.py                      # cpu and paper presets
    python benchmarks/train_throughput.py --presets cpu --steps 30

Random uint8 inputs at each preset's input size: the figure is the network's cost alone
(the data cache makes input handling negligible during training).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from deeptrack_cli.configs.presets import preset_config
from deeptrack_cli.model.network import CLASS_LOGITS, DeepTrackNet
from deeptrack_cli.model.runtime import Runtime, bf16_supported, pick_runtime, to_input
from deeptrack_cli.train.task import Batch, ClassTask
from deeptrack_cli.train.trainer import train_step


def train_rate(preset: str, runtime: Runtime, batch: int, steps: int, warmup: int = 3) -> float:
    torch.manual_seed(0)
    model = DeepTrackNet(preset_config(preset, 8)).to(runtime.device, memory_format=torch.channels_last)
    optimizer = torch.optim.SGD(model.parameters(), lr=0.01, momentum=0.9)
    size = model.config.input_size
    rng = np.random.default_rng(0)
    images = rng.integers(0, 255, (batch, size, size, 3), dtype=np.uint8)
    batch_pairs = Batch(images, images, rng.integers(0, 8, batch), np.zeros((batch, 2), np.float32))
    tasks = [ClassTask(np.zeros((8, 2)), 0.0)]
    model.train()
    for step in range(warmup + steps):
        if step == warmup:
            start = time.perf_counter()
        train_step(model, optimizer, tasks, batch_pairs, runtime)
    if runtime.device.type == "cuda":
        torch.cuda.synchronize()
    return steps * batch / (time.perf_counter() - start)


@torch.no_grad()
def inference_ms(preset: str, runtime: Runtime, repeats: int = 30) -> float:
    model = DeepTrackNet(preset_config(preset, 8)).to(runtime.device, memory_format=torch.channels_last).eval()
    size = model.config.input_size
    image = np.random.default_rng(0).integers(0, 255, (1, size, size, 3), dtype=np.uint8)
    times = []
    for _ in range(repeats + 3):
        start = time.perf_counter()
        with runtime.autocast():
            model(to_input(image, runtime), to_input(image, runtime))[CLASS_LOGITS].float().argmax()
        times.append(time.perf_counter() - start)
    return 1000 * float(np.median(times[3:]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--presets", default="cpu,paper")
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    base = pick_runtime("fp32")
    precisions = [("fp32", False)] + ([("bf16", True)] if bf16_supported(base.device) else [])
    rows = []
    print(f"device {base.device.type}, {torch.get_num_threads()} threads, batch {args.batch}")
    print(f"{'preset':<8}{'precision':<11}{'train pairs/s':>14}{'infer ms/pair (batch 1)':>26}")
    for preset in args.presets.split(","):
        steps = args.steps if preset != "paper" else max(3, args.steps // 6)
        for name, bf16 in precisions:
            runtime = Runtime(base.device, bf16)
            row = {"preset": preset, "precision": name,
                   "train_pairs_per_second": round(train_rate(preset, runtime, args.batch, steps), 1),
                   "inference_ms_per_pair": round(inference_ms(preset, runtime), 2)}
            rows.append(row)
            print(f"{preset:<8}{name:<11}{row['train_pairs_per_second']:>14}{row['inference_ms_per_pair']:>26}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
