"""Table 1 of two networks per fold, one per view, their answers averaged (`deeptrack combine`).

For every fold of the split (`cv`'s: `--folds` cut by `--split-seed`) this trains, where its run
folder is not finished, the whole-band network (`cpu` preset, cosine schedule) and the window
network (the same with `--window 0.5 --window-fit 4 --window-coords`) on the other folds, as
`deeptrack train --val-positions <fold>` does (`--resume` continues a partial one); combines
them into `OUT/views_fK.pt`; and scores the fold's pairs as `deeptrack evaluate` scores that
checkpoint (each member decodes the pairs its own way, answers mirror-averaged, class
probabilities averaged). Each member alone, the average, per-position accuracy, v and w RMSE
go to `OUT/table1_views.json`, merged fold by fold, so an
interrupted run loses at most the fold it was in. `--members` picks other networks (the same two
at a second seed: `cos14s1`, `wincos14s1`) and `--tag` names their ensembles and table.
docs/training.md ("Two networks per fold, five folds"):

    python benchmarks/table1_views.py --data data/deeptrack.h5 --out runs
    python benchmarks/table1_views.py --members cos14,cos14s1,wincos14 --tag views3
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from deeptrack_cli.data.split import split_for
from deeptrack_cli.files import write_json
from deeptrack_cli.model.checkpoint import checkpoint_classes, load_checkpoint, models_from_checkpoint, write_ensemble
from deeptrack_cli.model.ensemble import average_answers
from deeptrack_cli.model.inference import answer_classes, answer_velocities, class_probabilities
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.train.evaluate import member_answers
from deeptrack_cli.train.kinds import dataset_kind

COMMON = ["--preset", "cpu", "--lr-shape", "cosine"]
WINDOW = ["--window", "0.5", "--window-fit", "4", "--window-coords"]
# the networks a fold's ensemble may hold, by run-folder name: the whole band and the window, each at two seeds
MEMBERS = {"cos14": [], "wincos14": WINDOW, "cos14s1": ["--seed", "1"], "wincos14s1": [*WINDOW, "--seed", "1"]}
EPOCHS = 14  # the cpu preset's


def finished(folder: Path) -> bool:
    results = folder / "results.csv"
    return (folder / "weights" / "last.pt").is_file() and results.is_file() and \
        len(results.read_text().strip().splitlines()) - 1 >= EPOCHS


def train_member(data: str, folder: Path, positions: list[str], extra: list[str]) -> float:
    """Train one member unless its folder is finished; the seconds it took (0 when it was)."""
    if finished(folder):
        return 0.0
    resume = ["--resume"] if (folder / "weights" / "last.pt").is_file() else []
    command = [sys.executable, "-m", "deeptrack_cli", "train", "--data", data, *COMMON, *extra,
               "--val-positions", ",".join(positions), "--out", str(folder), *resume]
    print(" ".join(command[2:]), flush=True)
    started = time.perf_counter()
    subprocess.run(command, check=True)
    return time.perf_counter() - started


def score_fold(model: Path, data: str, positions: list[str]) -> dict:
    """The ensemble's figures on the fold's pairs, and each member's alone."""
    checkpoint = load_checkpoint(model)
    classes, runtime, kind = checkpoint_classes(checkpoint), pick_runtime(), dataset_kind(data)
    with kind.open(data) as handle:
        names, _ = kind.resolve(handle, tuple(positions), ())
        members = models_from_checkpoint(checkpoint)
        _, answers, pairs = member_answers(kind, handle, names, members, runtime, classes, True)
    averaged = average_answers(answers)
    predicted = answer_classes(averaged, classes)
    error = answer_velocities(averaged, classes) - pairs.velocity
    right = predicted == pairs.label
    return {"positions": positions, "pairs": int(len(right)), "accuracy": float(right.mean()),
            "members": [float((class_probabilities(a).argmax(1) == pairs.label).mean()) for a in answers],
            "per_position": {name: float(right[pairs.position == name].mean()) for name in names},
            "v_rmse": float(np.sqrt((error[:, 0] ** 2).mean())), "w_rmse": float(np.sqrt((error[:, 1] ** 2).mean()))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deeptrack.h5", help="the pair dataset")
    parser.add_argument("--out", default="runs", help="folder of the members' run folders and the ensembles")
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--split-seed", type=int, default=0)
    parser.add_argument("--only", default="", help="comma-separated fold numbers (1-based); empty: all")
    parser.add_argument("--no-train", action="store_true", help="score the folds whose members are finished only")
    parser.add_argument("--members", default="cos14,wincos14", help=f"comma-separated, of {', '.join(MEMBERS)}")
    parser.add_argument("--tag", default="views", help="names the ensembles (OUT/TAG_fK.pt) and the table "
                        "(OUT/table1_TAG.json)")
    args = parser.parse_args()
    members = {name: MEMBERS[name] for name in args.members.split(",")}
    out = Path(args.out)
    kind = dataset_kind(args.data)
    with kind.open(args.data) as handle:
        info = kind.info(handle)
        folds = split_for(kind.groups(handle), info.fingerprint, args.data, None, args.folds, args.split_seed)["folds"]
    table_file = out / f"table1_{args.tag}.json"
    table = json.loads(table_file.read_text()) if table_file.is_file() else {}
    wanted = [int(k) for k in args.only.split(",") if k] or list(range(1, len(folds) + 1))
    for k in wanted:
        positions = folds[k - 1]
        folders = [out / f"{name}_f{k}" for name in members]
        if args.no_train and not all(map(finished, folders)):
            continue
        seconds = [train_member(args.data, f, positions, extra) for f, extra in zip(folders, members.values(),
                                                                                    strict=True)]
        model = write_ensemble([f / "weights" / "last.pt" for f in folders], out / f"{args.tag}_f{k}.pt")
        table[str(k)] = {**score_fold(model, args.data, positions), "model": str(model),
                         "train_seconds_here": seconds, "dataset_fingerprint": info.fingerprint}
        write_json(table_file, table)
        row = table[str(k)]
        print(f"fold {k} ({','.join(positions)}): {row['accuracy']:.4f} averaged, members "
              f"{', '.join(f'{a:.4f}' for a in row['members'])}; per position "
              f"{', '.join(f'{p} {a:.3f}' for p, a in row['per_position'].items())}", flush=True)
    done = [table[str(k)]["accuracy"] for k in range(1, len(folds) + 1) if str(k) in table]
    if len(done) == len(folds):
        print(f"Table 1, {len(folds)} folds: " + " ".join(f"{a:.4f}" for a in done)
              + f"; mean {np.mean(done):.4f}, lowest {min(done):.4f}")


if __name__ == "__main__":
    main()
