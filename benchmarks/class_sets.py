"""Classification against regression for 8, 16, 24 and 48 velocity classes: one comparison.

    python benchmarks/class_sets.py --data runs/paper/data/deeptrack.h5 --out runs/paper/class_sets --jobs 2
    python benchmarks/class_sets.py --data data/deeptrack.h5 --preset quick --jobs 2   # a shorter run
    python benchmarks/class_sets.py --markdown                                       # the stored tables

For each shipped class table the dataset is relabelled from its stored velocities
(`deeptrack relabel`) and `deeptrack cv` trains the class head on it (5 folds of whole
positions, split seed 0, the held-out fold choosing nothing). The regression head
(`--heads velocity`) never sees a label, so one cross-validation serves every table: its
answered [v, w] per held-out pair is scored against each table's labels by its nearest
class. Per table and method: 5-fold accuracy (mean +- std), RMSE of the answered velocity
against the commanded one, and the time of the 5 folds. Writes
class_sets.json and a plot of accuracy and RMSE against the number of classes (class_sets.png)
into --out and to --json (benchmarks/results/class_sets.json). With --out inside a reproduce
run folder (RUN/class_sets), `deeptrack reproduce --out RUN` puts the comparison in its report.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from deeptrack_cli.configs.relabel import RelabelConfig  # noqa: E402
from deeptrack_cli.configs.train import CVConfig, TrainConfig  # noqa: E402
from deeptrack_cli.data.dataset import open_pairs  # noqa: E402
from deeptrack_cli.data.layout import POSITIONS_GROUP  # noqa: E402
from deeptrack_cli.data.relabel import relabel  # noqa: E402
from deeptrack_cli.domain.classes import load_class_file, nearest_class  # noqa: E402
from deeptrack_cli.provenance import provenance  # noqa: E402
from deeptrack_cli.reproduce.report import class_set_table  # noqa: E402
from deeptrack_cli.train.cross_validation import cross_validate  # noqa: E402
from deeptrack_cli.train.table1 import mean_and_std  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
TABLES = ("paper8", "grid16", "grid24", "grid48")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/deeptrack.h5")
    parser.add_argument("--out", type=Path, default=Path("runs/class-sets"))
    parser.add_argument("--tables", default=",".join(TABLES))
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--epochs", type=int, default=None, help="epochs per fold (default: the preset's)")
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=1, help="folds trained at once (cv --jobs)")
    parser.add_argument("--json", type=Path, default=RESULTS / "class_sets.json")
    parser.add_argument("--markdown", action="store_true", help="only print the table of --json as Markdown")
    args = parser.parse_args()
    if args.markdown:
        print(markdown(json.loads(args.json.read_text())))
        return
    args.out.mkdir(parents=True, exist_ok=True)
    tables = args.tables.split(",")
    base = TrainConfig(data=args.data, preset=args.preset, epochs=args.epochs)
    classified = {}
    for name in tables:
        table = load_class_file(name)
        classified[name] = run_cv(args, dataclasses.replace(base, data=labelled_with(args, name, table)),
                                  f"class-{name}")
    regression, regression_seconds = run_cv(args, base, "regression", heads=("velocity",))
    rows = []
    for name, (classification, seconds) in classified.items():
        table = load_class_file(name)
        rows.append({"table": name, "classes": len(table),
                     "classification": {**scored(classification), "seconds": seconds},
                     "regression": {**scored_against(regression, table), "seconds": regression_seconds}})
        print(json.dumps(rows[-1]), flush=True)
    payload = {"provenance": provenance(), "data": args.data, "preset": args.preset, "epochs": args.epochs,
               "folds": args.folds, "split_seed": 0, "rows": rows}
    for path in {args.out / "class_sets.json", args.json}:  # beside the runs (the report reads it) and here
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(payload, indent=1))
        plot(rows, path.with_suffix(".png"))
    print(markdown(payload))


def labelled_with(args, name: str, table: np.ndarray) -> str:
    """The dataset labelled with ``table``: --data itself if it already is, else a relabelled copy in --out."""
    with open_pairs(args.data) as handle:
        own = np.asarray(handle.attrs["classes"])
    if own.shape == table.shape and np.allclose(own, table):
        return args.data
    relabelled = args.out / f"data-{name}.h5"
    if not relabelled.is_file():
        relabel(RelabelConfig(data=args.data, classes=name, out=str(relabelled)))
    return str(relabelled)


def run_cv(args, train: TrainConfig, name: str, heads: tuple[str, ...] = ()) -> tuple[Path, float]:
    """`deeptrack cv` into args.out/name (resumed if it is there); its folder and wall seconds."""
    folder = args.out / f"cv-{name}"
    config = CVConfig(folds=args.folds, split_seed=0, out=str(folder), jobs=args.jobs,
                      train=dataclasses.replace(train, heads=heads))
    timing = folder / "seconds.json"
    started = time.perf_counter()
    cross_validate(config, resume=folder.exists())
    if not timing.is_file():  # a resumed run keeps the time of the run that trained the folds
        timing.write_text(json.dumps({"seconds": time.perf_counter() - started}))
    return folder, json.loads(timing.read_text())["seconds"]


def scored(folder: Path) -> dict:
    cv = json.loads((folder / "cv.json").read_text())
    summary = _summary(cv["accuracy_per_fold"], cv["v_rmse_per_fold"], cv["w_rmse_per_fold"])
    if cv.get("single_view_accuracy_per_fold"):
        summary["single_view_accuracy_per_fold"] = cv["single_view_accuracy_per_fold"]
    return summary


def scored_against(folder: Path, table: np.ndarray) -> dict:
    """The regression's held-out answers of ``folder`` scored with ``table``'s nearest class."""
    cv = json.loads((folder / "cv.json").read_text())
    data = json.loads((folder / "config.json").read_text())["cv"]["train"]["data"]
    accuracies = []
    with open_pairs(data) as handle:
        for k, held_out in enumerate(cv["folds"], start=1):
            answered = np.asarray(json.loads((folder / f"fold_{k}" / "fold_result.json").read_text())["velocity"])
            commanded = np.concatenate([handle[POSITIONS_GROUP][name]["velocity"][()] for name in held_out])
            accuracies.append(float((nearest_class(table, answered) == nearest_class(table, commanded)).mean()))
    return _summary(accuracies, cv["v_rmse_per_fold"], cv["w_rmse_per_fold"])


def _summary(accuracies, v_rmse, w_rmse) -> dict:
    mean, std = mean_and_std(accuracies)
    return {"accuracy_per_fold": accuracies, "accuracy_mean": mean, "accuracy_std": std,
            "v_rmse": float(np.mean(v_rmse)), "w_rmse": float(np.mean(w_rmse))}


def plot(rows: list[dict], path: Path) -> None:
    counts = [row["classes"] for row in rows]
    fig, (acc, err) = plt.subplots(1, 2, figsize=(10, 3.8))
    for method, marker in (("classification", "o-"), ("regression", "s--")):
        acc.errorbar(counts, [r[method]["accuracy_mean"] for r in rows], [r[method]["accuracy_std"] for r in rows],
                     fmt=marker, capsize=3, label=method)
        err.plot(counts, [r[method]["v_rmse"] for r in rows], marker, label=f"{method}, v (m/s)")
        err.plot(counts, [r[method]["w_rmse"] for r in rows], marker, alpha=0.5, label=f"{method}, w (rad/s)")
    acc.set(xlabel="classes", ylabel="5-fold accuracy", xticks=counts)
    err.set(xlabel="classes", ylabel="RMSE of the answered velocity", xticks=counts)
    for ax in (acc, err):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def markdown(payload: dict) -> str:
    return "\n".join(class_set_table(payload))


if __name__ == "__main__":
    main()
