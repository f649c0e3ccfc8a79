"""What the robot detector costs a frame on one core, and (with --data) how well it finds robots.

    python benchmarks/detector.py                                   # models/detector.pt, 200 frames, torch and ONNX
    python benchmarks/detector.py --model runs/det/weights/best.pt --data test_empty.h5,test_single.h5

Inference: one 160x120 frame at a time (batch 1, as the closed loop asks), torch on one thread, and
the ONNX export under onnxruntime on one thread, after a warm-up; the mean, the median and the 99th
percentile milliseconds, with the decoding into the perception record beside them. The goal is at
most 5 ms a frame (issue 42). With --data it also prints what `deeptrack evaluate --model M --data D`
prints: found robots, errors, the free floor and the identities through the tracker.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from deeptrack_cli.model.detector import answer, decode, parameter_count
from deeptrack_cli.model.detector_checkpoint import load_detector
from deeptrack_cli.provenance import git_commit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _options import machine  # noqa: E402

DEFAULT_MODEL = Path(__file__).resolve().parent.parent / "models" / "detector.pt"


def timings(answer, frames: np.ndarray, warmup: int = 20) -> list[float]:
    for frame in frames[:warmup]:
        answer(frame[None])
    out = []
    for frame in frames:
        started = time.perf_counter()
        answer(frame[None])
        out.append((time.perf_counter() - started) * 1000)
    return out


def summary(values: list[float]) -> dict[str, float]:
    return {"mean_ms": statistics.fmean(values), "median_ms": statistics.median(values),
            "p99_ms": float(np.percentile(values, 99))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL)
    parser.add_argument("--frames", type=int, default=200, help="frames timed (random pictures of the frame size)")
    parser.add_argument("--data", default="", help="recordings to score the detector on, joined by commas")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, _ = load_detector(args.model)
    config = model.config
    frames = np.random.default_rng(0).integers(0, 256, (args.frames, config.height, config.width, 3 * config.frames),
                                               dtype=np.uint8)

    def with_torch(batch: np.ndarray) -> dict[str, np.ndarray]:
        return answer(model, batch)

    results = {"machine": machine(), "commit": git_commit(), "model": str(args.model),
               "parameters": parameter_count(model), "frame": f"{config.width}x{config.height}",
               "torch": summary(timings(with_torch, frames))}
    answers = with_torch(frames[:1])
    results["decode"] = summary(timings(lambda batch: decode(answers, config), frames))
    onnx = _onnx_timings(model, frames, args.model)
    if onnx:
        results["onnxruntime"] = onnx
    print(f"{args.model} ({results['parameters']} parameters, {results['frame']}) on {results['machine']}, "
          f"one thread, commit {results['commit']}:")
    for name in ("torch", "onnxruntime", "decode"):
        if name in results:
            r = results[name]
            print(f"  {name:12s} {r['mean_ms']:.2f} ms a frame (median {r['median_ms']:.2f}, 99th percentile "
                  f"{r['p99_ms']:.2f})")
    if args.data:
        from deeptrack_cli.train.detector_eval import evaluate_detector, format_detector_evaluation

        evaluation = evaluate_detector(str(args.model), args.data)
        results["evaluation"] = evaluation.to_dict()
        print(format_detector_evaluation(evaluation))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


def _onnx_timings(model, frames: np.ndarray, source: Path) -> dict[str, float] | None:
    try:
        import onnxruntime
    except ImportError:
        return None
    from deeptrack_cli.model.detector_export import export_detector

    with tempfile.TemporaryDirectory() as folder:
        path, _ = export_detector(model, Path(folder) / "detector.onnx", source=source)
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = 1
        session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        return summary(timings(lambda batch: session.run(None, {"frames": batch}), frames))


if __name__ == "__main__":
    main()
