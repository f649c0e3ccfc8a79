"""The learned follower's network at batch 1 on this CPU: does it leave room for a 10 Hz camera?

    python benchmarks/follower_latency.py --model models/follower.pt

Times `Follower.act` on 160x120 frames (the network, the tracker, the planner), and the network alone,
with 1 and with all threads, fp32 and bf16 autocast; prints the median and 95th percentile.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from deeptrack_cli.follower import Follower
from deeptrack_cli.model.checkpoint import load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.inference import PairPredictor
from deeptrack_cli.model.runtime import pick_runtime


def timed(call, repeats: int) -> tuple[float, float]:
    for _ in range(10):
        call()
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        call()
        samples.append(1000 * (time.perf_counter() - started))
    return float(np.median(samples)), float(np.percentile(samples, 95))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", default="models/follower.pt")
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args()
    checkpoint = load_checkpoint(args.model)
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (120, 160, 3), dtype=np.uint8) for _ in range(8)]
    own = np.array([0.3, 0.1])
    rows = {}
    for threads in (1, torch.get_num_threads()):
        for precision in ("fp32", "bf16"):
            runtime = pick_runtime(precision, threads)
            predictor = PairPredictor(model_from_checkpoint(checkpoint), runtime)
            network = timed(lambda predictor=predictor: predictor(frames[0], frames[1], own), args.repeats)
            follower = Follower.on_pair_network(predictor, gap_seconds=0.5, standoff=2.0)
            clock = iter(range(10**9))
            act = timed(lambda follower=follower, clock=clock: follower.act(frames[next(clock) % 8],
                                                                            0.1 * next(clock), own), args.repeats)
            rows[f"{threads} thread(s), {precision}"] = {"network_ms": network, "act_ms": act}
            print(f"{threads} thread(s) {precision:<5} network {network[0]:.2f} ms (p95 {network[1]:.2f}), "
                  f"Follower.act {act[0]:.2f} ms (p95 {act[1]:.2f})")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
