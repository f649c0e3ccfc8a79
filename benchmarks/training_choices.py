"""Held-out accuracy of training variants on one fold: how the `cpu` defaults were chosen.

    python benchmarks/training_choices.py --data data/deeptrack.h5 --split data/splits.json
    python benchmarks/training_choices.py --data data/deeptrack.h5 --split data/splits.json \
        --variants soft0.1,hard --epochs 6 --per-position 100

Each variant is `deeptrack train --split FILE --fold K` with a few options changed; the
dataset is decoded once per input size and shared by the variants (the figures are the same
as separate `deeptrack train` runs, minus the repeated decode). Variants:

  hard        one-hot labels (`--label-softness 0`)
  soft<s>     soft labels of width s (`--label-softness s`), e.g. soft0.05, soft0.1, soft0.2
  soft<s>@<n> the same at an n x n input (the `cpu` preset otherwise), e.g. soft0.05@160
  .../rows<a>-<b>  the network sees the band of rows a..b of each frame (fractions of the
              height from the top) instead of the whole frame, e.g. soft0.1/rows0.2-0.9
  soft<s>/c16 the same with 16 channels in each branch's first conv instead of 32
  .../tanh    the paper's scaled tanh after every conv instead of ReLU, e.g. soft0.1/tanh
  .../reg     a velocity regression head beside the class head (`--heads class,velocity`)
  .../vel     the velocity regression head alone (`--heads velocity`; its class is the nearest)
  .../lr<x>   AdamW from x down to x/100 instead of 1e-3 -> 1e-5, e.g. soft0.1/lr3e-3

Prints one row per variant: held-out accuracy after the last epoch, the same with each pair's
answer averaged with its mirrored pair's (test-time augmentation), RMSE of the answered v and
w, train accuracy, seconds per epoch. `--json FILE` writes the rows.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import tempfile
import time
from pathlib import Path

import numpy as np

from deeptrack_cli.configs import presets
from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.data.dataset import open_pairs
from deeptrack_cli.data.layout import POSITIONS_GROUP, dataset_fingerprint
from deeptrack_cli.data.split import load_split
from deeptrack_cli.model.inference import answer_classes, predict_mirror_averaged
from deeptrack_cli.model.network import FULL_ROWS
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.train.kinds.pairs import PAIR_KIND
from deeptrack_cli.train.pairs import PairSet, load_pairs
from deeptrack_cli.train.trainer import fit

VARIANT = re.compile(r"^(hard|soft(?P<soft>[0-9.]+))(@(?P<size>\d+))?(/rows(?P<top>[0-9.]+)-(?P<bottom>[0-9.]+))?"
                     r"(?P<c16>/c16)?(?P<tanh>/tanh)?"
                     r"(?P<heads>/reg|/vel)?(/lr(?P<lr>[0-9.e-]+))?$")
HEADS = {None: (), "/reg": ("class", "velocity"), "/vel": ("velocity",)}


@dataclasses.dataclass(frozen=True)
class Variant:
    name: str
    softness: float
    input_size: int
    first_channels: int
    activation: str = "relu"
    heads: tuple[str, ...] = ()
    lr_start: float | None = None  # None: the preset's schedule
    rows: tuple[float, float] = FULL_ROWS

    @classmethod
    def parse(cls, text: str) -> Variant:
        match = VARIANT.match(text)
        if not match:
            raise SystemExit(f"unknown variant {text!r}; see --help for the forms")
        cpu = presets.PRESETS["cpu"].network
        return cls(text, float(match["soft"] or 0.0), int(match["size"] or cpu["input_size"]),
                   16 if match["c16"] else cpu["branch_channels"][0], "scaled_tanh" if match["tanh"] else "relu",
                   HEADS[match["heads"]], float(match["lr"]) if match["lr"] else None,
                   (float(match["top"]), float(match["bottom"])) if match["top"] else FULL_ROWS)

    def register_preset(self) -> str:
        """A preset named after the variant: the `cpu` preset and schedule with its changes."""
        name = f"bench-{self.name}"
        cpu = presets.PRESETS["cpu"]
        network = {**cpu.network, "input_size": self.input_size, "activation": self.activation, "input_rows": self.rows,
                   "branch_channels": (self.first_channels, *cpu.network["branch_channels"][1:])}
        schedule = dict(cpu.schedule)
        if self.lr_start is not None:
            schedule.update(lr_start=self.lr_start, lr_end=self.lr_start / 100)
        presets.PRESETS[name] = presets.Preset(network, schedule)
        return name


def first_pairs(pairs: PairSet, per_position: int) -> PairSet:
    return pairs.where(pairs.index < per_position) if per_position else pairs


def _rounded(value: float | None) -> float | None:
    """A figure a variant may lack (the regression's nearest class) as JSON null, not NaN."""
    return None if value is None or value != value else round(float(value), 4)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/deeptrack.h5")
    parser.add_argument("--split", required=True, help="split file made by `deeptrack split`")
    parser.add_argument("--fold", type=int, default=1, help="held-out fold (1-based)")
    parser.add_argument("--variants", default="hard,soft0.05,soft0.1,soft0.2,soft0.05@160,soft0.1/c16")
    parser.add_argument("--epochs", type=int, default=6)
    parser.add_argument("--per-position", type=int, default=0, help="first N pairs of each position (0: all)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    variants = [Variant.parse(v.strip()) for v in args.variants.split(",") if v.strip()]
    with open_pairs(args.data) as handle:
        folds = load_split(args.split, dataset_fingerprint(handle))["folds"]
        info = PAIR_KIND.info(handle)
        names = sorted(handle[POSITIONS_GROUP])
        caches = {view: first_pairs(load_pairs(handle, names, view[0], rows=view[1]), args.per_position)
                  for view in sorted({(v.input_size, v.rows) for v in variants})}
    held_out = folds[args.fold - 1]
    trained_on = [p for k, fold in enumerate(folds) if k != args.fold - 1 for p in fold]
    rows = []
    for variant in variants:
        pairs = caches[(variant.input_size, variant.rows)]
        config = TrainConfig(data=args.data, preset=variant.register_preset(), epochs=args.epochs,
                             label_softness=variant.softness, train_positions=tuple(trained_on),
                             val_positions=tuple(held_out), heads=variant.heads)
        with tempfile.TemporaryDirectory() as folder:
            started = time.monotonic()
            result = fit(config, pairs.subset(trained_on), pairs.subset(held_out), info, Path(folder))
        seconds = [row["seconds"] for row in result.history]
        test = pairs.subset(held_out)
        runtime = pick_runtime(config.precision, config.threads)
        averaged = predict_mirror_averaged(result.model.to(runtime.device), test.image1, test.image2, runtime,
                                           info.classes)
        rows.append({"variant": variant.name, "epochs": args.epochs, "fold": args.fold,
                     "held_out_accuracy": round(result.final["val_accuracy"], 4),
                     "held_out_accuracy_mirror_averaged": round(float(
                         (answer_classes(averaged, info.classes) == test.label).mean()), 4),
                     "held_out_nearest_accuracy": _rounded(result.final.get("val_nearest_accuracy")),  # JSON null
                     "v_rmse": round(result.final["val_v_rmse"], 4), "w_rmse": round(result.final["val_w_rmse"], 4),
                     "train_accuracy": round(result.final["train_accuracy"], 4),
                     "seconds_per_epoch": round(float(np.mean(seconds)), 1),
                     "total_seconds": round(time.monotonic() - started, 1)})
        print(json.dumps(rows[-1]), flush=True)
    print(f"\nfold {args.fold} held out ({', '.join(held_out)}), {args.epochs} epochs")
    print("| variant | held-out accuracy | mirror-averaged | v RMSE | w RMSE | train accuracy | s/epoch |\n"
          "|---|---|---|---|---|---|---|")
    for row in rows:
        print(f"| {row['variant']} | {row['held_out_accuracy']:.3f} | {row['held_out_accuracy_mirror_averaged']:.3f} | "
              f"{row['v_rmse']:.3f} | {row['w_rmse']:.3f} | {row['train_accuracy']:.3f} | {row['seconds_per_epoch']} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2, allow_nan=False))


if __name__ == "__main__":
    main()
