"""`deeptrack combine --runs`: Table 1 of finished cross-validations' networks, fold by fold, averaged.

Two cross-validations of the same stop-and-go dataset and split (say one of the whole band, one of a
window around the target) give two networks per fold; this makes each fold's pair one
ensemble checkpoint (`fold_K/weights/last.pt`, as `deeptrack combine --models` writes),
scores it on the fold's held-out positions as `cv` scores a fold (mirror-averaged where the
runs were, the single view beside it), and writes the cv folder's tables from those answers.
Nothing is trained: it takes the time of decoding and answering the held-out pairs once per
member.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from deeptrack_cli.configs.loader import config_from_dict
from deeptrack_cli.configs.train import CombineConfig, CVConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_json
from deeptrack_cli.formats import STOP_AND_GO, require_mode
from deeptrack_cli.model.checkpoint import checkpoint_classes, load_checkpoint, models_from_checkpoint, write_ensemble
from deeptrack_cli.model.ensemble import average_answers
from deeptrack_cli.model.inference import answer_classes, answer_velocities
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.runs import CONFIG_FILE, open_run_folder, write_config
from deeptrack_cli.train.evaluate import member_answers
from deeptrack_cli.train.kinds import KINDS
from deeptrack_cli.train.kinds.base import FOLD_RESULT
from deeptrack_cli.train.kinds.pairs import PAIR_KIND, CVResult


def combine_cross_validations(config: CombineConfig, on_fold: Callable[[int, int], None] | None = None,
                              resume: bool = False) -> CVResult:
    """Each fold's networks of the runs ``config.runs`` as one ensemble, scored; the combined Table 1.

    ``resume`` continues an interrupted combination of the same runs at the fold it stopped in."""
    if len(config.runs) < 2:
        raise UserInputError(f"--runs needs at least two cross-validation folders, got {len(config.runs)}; pass them "
                             "comma-separated, e.g. --runs runs/cv_whole,runs/cv_window")
    stored = [_finished_run(Path(run)) for run in config.runs]
    cv, folds = stored[0]["cv"], stored[0]["folds"]
    for run, other in zip(config.runs[1:], stored[1:], strict=True):
        if other["folds"] != folds or other["fingerprint"] != stored[0]["fingerprint"]:
            raise UserInputError(f"{run} was cross-validated on another split or dataset than {config.runs[0]}; "
                                 "combine runs of the same dataset and split")
        if other["cv"].test_mirror != cv.test_mirror:
            raise UserInputError(f"{run} scored its folds with test_mirror {other['cv'].test_mirror}, "
                                 f"{config.runs[0]} with {cv.test_mirror}; combine runs scored the same way")
    require_mode(cv.train.data, STOP_AND_GO, "--runs", "it combines Table 1 runs of a dataset of pairs")
    kind = KINDS[STOP_AND_GO]
    with kind.open(cv.train.data) as handle:
        info = kind.info(handle)
        groups = kind.groups(handle)
    if info.fingerprint != stored[0]["fingerprint"]:
        raise UserInputError(f"{cv.train.data} is not the dataset {config.runs[0]} was cross-validated on "
                             "(its fingerprint differs); restore that file")
    _check_resumable(Path(config.destination), config, resume)
    folder = open_run_folder(config.destination, resume=resume)
    write_json(folder / "split.json", stored[0]["split"])
    write_config(folder, {"combine": config.to_dict(), "cv": cv.to_dict(),
                          "dataset": kind.dataset_record(info)})
    for k, held_out in enumerate(folds):
        if (folder / f"fold_{k + 1}" / FOLD_RESULT).is_file():
            continue  # scored before the interruption
        if on_fold:
            on_fold(k + 1, len(folds))
        members = [Path(run) / f"fold_{k + 1}" / "weights" / "last.pt" for run in config.runs]
        model = write_ensemble(members, folder / f"fold_{k + 1}" / "weights" / "last.pt")
        write_json(folder / f"fold_{k + 1}" / FOLD_RESULT, score_fold(model, cv.train.data, held_out, cv.test_mirror))
    decoded = []

    def load():
        if not decoded:  # the labels and velocities of every pair: any member's decoding gives them
            with kind.open(cv.train.data) as handle:
                first = models_from_checkpoint(load_checkpoint(folder / "fold_1" / "weights" / "last.pt"))[0]
                decoded.append(kind.decode(handle, groups, first.config, 0))
        return decoded[0]

    return PAIR_KIND.cv_result(cv, info, groups, folds, folder, load)


def score_fold(model: Path, data: str, held_out: list[str], test_mirror: bool) -> dict:
    """The fold result `cv` writes, for an ensemble checkpoint: each member answers the pairs as it sees them."""
    checkpoint = load_checkpoint(model)
    classes, runtime = checkpoint_classes(checkpoint), pick_runtime()
    with PAIR_KIND.open(data) as handle:
        single, mirrored, pairs = member_answers(PAIR_KIND, handle, held_out, models_from_checkpoint(checkpoint),
                                                 runtime, classes, test_mirror)
    outputs = average_answers(mirrored or single)
    predicted = answer_classes(outputs, classes)
    result = {"held_out": list(held_out), "predicted": predicted.tolist(),
              "velocity": answer_velocities(outputs, classes).round(5).tolist(),
              "accuracy": float((predicted == pairs.label).mean()), "members": len(single)}
    if test_mirror:
        result["single_view_accuracy"] = float((answer_classes(average_answers(single), classes)
                                                == pairs.label).mean())
    return result


def _check_resumable(out: Path, config: CombineConfig, resume: bool) -> None:
    if not out.exists():
        return
    if not resume:
        raise UserInputError(f"{out} exists; pass --resume to continue it, or choose another --out")
    stored = out / CONFIG_FILE
    runs = json.loads(stored.read_text()).get("combine", {}).get("runs") if stored.is_file() else None
    if runs != list(config.runs):
        raise UserInputError(f"{out} holds no combination of the runs {', '.join(config.runs)}; resume it with the "
                             "runs it was made of, or choose another --out")


def _finished_run(run: Path) -> dict:
    """A finished cross-validation's settings, split and fingerprint, or why it cannot be combined."""
    config_file = run / CONFIG_FILE
    if not config_file.is_file() or not (run / "split.json").is_file():
        raise UserInputError(f"{run} is not a cross-validation folder (no {CONFIG_FILE} and split.json); pass "
                             "folders made by `deeptrack cv`")
    stored = json.loads(config_file.read_text())
    if "cv" not in stored:
        raise UserInputError(f"{run} is not a cross-validation folder (its {CONFIG_FILE} has no cv section); "
                             "pass folders made by `deeptrack cv`")
    split = json.loads((run / "split.json").read_text())
    folds = split["folds"]
    unfinished = [k + 1 for k in range(len(folds)) if not (run / f"fold_{k + 1}" / FOLD_RESULT).is_file()]
    if unfinished:
        raise UserInputError(f"{run} has unfinished folds ({', '.join(map(str, unfinished))}); finish it with "
                             f"`deeptrack cv --resume --out {run}` first")
    return {"cv": config_from_dict(CVConfig, stored["cv"], f"{config_file} cv"), "split": split, "folds": folds,
            "fingerprint": stored.get("dataset", {}).get("fingerprint")}

