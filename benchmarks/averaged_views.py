"""Table 1 accuracy of several pair networks' answers averaged: does a second view add what one lacks?

Each network answers the held-out pairs mirror-averaged (as `deeptrack evaluate` does by default);
their class probabilities are averaged and the accuracy of each alone and of the average printed.
docs/training.md ("Two networks, one per view") used it on folds 1 and 4:

    python benchmarks/averaged_views.py --data data/deeptrack.h5 --positions 05,07,17,18 \\
        runs/cos14_f4/weights/last.pt runs/wincos14_f4/weights/last.pt
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from deeptrack_cli.data.kinds import dataset_kind
from deeptrack_cli.model.checkpoint import check_classes, checkpoint_classes, load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.inference import predict_pairs
from deeptrack_cli.model.network import CLASS_LOGITS
from deeptrack_cli.model.runtime import pick_runtime


def class_probabilities(model_path: str, data: str, positions: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(N, K) mirror-averaged class probabilities of one network on the positions' pairs, and their labels."""
    checkpoint = load_checkpoint(model_path)
    model, classes, runtime = model_from_checkpoint(checkpoint), checkpoint_classes(checkpoint), pick_runtime()
    kind = dataset_kind(data)
    with kind.open(data) as handle:
        check_classes(classes, np.asarray(handle.attrs["classes"]), model_path, data)
        names, _ = kind.resolve(handle, positions, ())
        pairs = kind.decode(handle, names, model.config, 0)
    model = model.to(runtime.device, memory_format=torch.channels_last)
    logits = np.asarray(predict_pairs(model, pairs.image1, pairs.image2, runtime, classes, True)[CLASS_LOGITS],
                        dtype=np.float64)
    exp = np.exp(logits - logits.max(axis=1, keepdims=True))
    return exp / exp.sum(axis=1, keepdims=True), np.asarray(pairs.label)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", help="pair checkpoints with a class head, trained on the same classes")
    parser.add_argument("--data", required=True, help="the pair dataset")
    parser.add_argument("--positions", required=True, help="held-out positions, comma-separated")
    args = parser.parse_args()
    positions = tuple(args.positions.split(","))
    answers, labels = [], None
    for path in args.models:
        probabilities, labels = class_probabilities(path, args.data, positions)
        answers.append(probabilities)
        print(f"{path}: {(probabilities.argmax(1) == labels).mean():.4f}")
    averaged = np.mean(answers, axis=0)
    print(f"averaged ({len(answers)} networks, {len(labels)} pairs): {(averaged.argmax(1) == labels).mean():.4f}")


if __name__ == "__main__":
    main()
