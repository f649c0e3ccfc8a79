"""The dataset-kind seam: a file's kind asked once, and one cross-validation for both kinds."""

from __future__ import annotations

import pytest

from deeptrack_cli.configs.train import CVConfig, TrainConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.formats import CONTINUOUS, STOP_AND_GO
from deeptrack_cli.train.cross_validation import cross_validate
from deeptrack_cli.train.kinds import dataset_kind
from tests.pins import pins
from tests.test_kind_pins import PIN_FILE, digest

PAIRS_TRAIN = dict(preset="tiny", epochs=2, batch_size=8, threads=1, lr_start=0.05, lr_end=0.005)
EPISODES_TRAIN = dict(preset="follower-tiny", epochs=1, batch_size=8, threads=1)


def test_each_file_is_asked_its_kind(tiny_dataset, tiny_episodes, tmp_path):
    assert dataset_kind(tiny_dataset).name == STOP_AND_GO and dataset_kind(tiny_dataset).unit == "position"
    assert dataset_kind(tiny_episodes).name == CONTINUOUS and dataset_kind(tiny_episodes).unit == "episode"
    missing = tmp_path / "none.h5"
    assert dataset_kind(missing).name == STOP_AND_GO  # the pair reader says what is wrong with it
    with pytest.raises(UserInputError, match="does not exist"):
        dataset_kind(missing).open(missing)
    with dataset_kind(tiny_episodes).open(tiny_episodes) as handle:
        assert dataset_kind(tiny_episodes).resolve(handle, ("1",), ("2",)) == (["0001"], ["0002"])


@pytest.mark.parametrize(("data", "kind", "folds", "train"), [
    ("learnable_dataset", "pairs", 2, PAIRS_TRAIN),
    ("tiny_episodes", "episodes", 3, EPISODES_TRAIN),
])
def test_folds_in_parallel_report_progress_and_keep_the_serial_figures(data, kind, folds, train, request, tmp_path):
    path = request.getfixturevalue(data)
    reports = []
    config = CVConfig(folds=folds, jobs=folds, out=str(tmp_path / "cv"), train=TrainConfig(data=str(path), **train))
    cross_validate(config, on_progress=lambda done, total, **_: reports.append((done, total)))
    assert reports and reports[-1][0] == reports[-1][1] > 0, "the workers' training steps are reported"
    expected = pins(PIN_FILE)[kind]["cv"]  # made by folds one after another
    out = tmp_path / "cv"
    for name in ["cv.json", *(f"fold_{k}/fold_result.json" for k in range(1, folds + 1))]:
        assert digest((out / name).read_text()) == expected[name], name
