"""Table 1 accuracy of several pair networks' answers averaged: does a second view add what one lacks?

Each network answers the held-out pairs mirror-averaged (as `deeptrack evaluate` does by default),
decoded as it sees them; their class probabilities are averaged and the accuracy of each alone and
of the average printed. The same average as `deeptrack combine` + `deeptrack evaluate`, without
writing a checkpoint. docs/training.md ("Two networks, one per view") used it on folds 1 and 4:

    python benchmarks/averaged_views.py --data data/deeptrack.h5 --positions 05,07,17,18 \\
        runs/cos14_f4/weights/last.pt runs/wincos14_f4/weights/last.pt
"""

from __future__ import annotations

import argparse

import numpy as np

from deeptrack_cli.model.checkpoint import check_classes, checkpoint_classes, load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.ensemble import average_answers
from deeptrack_cli.model.inference import answer_classes
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.train.evaluate import member_answers
from deeptrack_cli.train.kinds import dataset_kind


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", help="pair checkpoints with a class head, trained on the same classes")
    parser.add_argument("--data", required=True, help="the pair dataset")
    parser.add_argument("--positions", required=True, help="held-out positions, comma-separated")
    args = parser.parse_args()
    checkpoints = [load_checkpoint(path) for path in args.models]
    classes, kind = checkpoint_classes(checkpoints[0]), dataset_kind(args.data)
    with kind.open(args.data) as handle:
        for path, checkpoint in zip(args.models, checkpoints, strict=True):
            check_classes(checkpoint_classes(checkpoint), np.asarray(handle.attrs["classes"]), path, args.data)
        names, _ = kind.resolve(handle, tuple(args.positions.split(",")), ())
        _, answers, pairs = member_answers(kind, handle, names, [model_from_checkpoint(c) for c in checkpoints],
                                           pick_runtime(), classes, True)
    for path, answer in zip(args.models, answers, strict=True):
        print(f"{path}: {(answer_classes(answer, classes) == pairs.label).mean():.4f}")
    averaged = answer_classes(average_answers(answers), classes)
    print(f"averaged ({len(answers)} networks, {len(pairs.label)} pairs): {(averaged == pairs.label).mean():.4f}")


if __name__ == "__main__":
    main()
