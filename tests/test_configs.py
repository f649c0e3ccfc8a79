"""One config per stage: JSON round trips, presets resolved on use, options built from the fields."""

from __future__ import annotations

import dataclasses
import json

import pytest
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.cli.options import field_comments, field_options
from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.loader import config_from_dict
from deeptrack_cli.configs.presets import PRESETS
from deeptrack_cli.configs.reproduce import ReproduceConfig, quick_config
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.train import CVConfig, TrainConfig
from deeptrack_cli.errors import UserInputError
from tests.test_collect_cli import assert_one_line_error

STAGES = [
    CollectConfig(positions=4, pairs=8, step_seconds=3.0, forward_m=(1.0, 2.0), lateral_m=(-0.2, 0.2)),
    TrainConfig(preset="tiny", epochs=3, train_positions=("00", "01"), label_softness=0.05),
    TrainConfig().resolved(),
    CVConfig(folds=3, train=TrainConfig(preset="paper")),
    TrackConfig(policies=("oracle", "still"), scenario="uniform", episodes=2),
    ReproduceConfig(),
    quick_config(),
]


@pytest.mark.parametrize("config", STAGES, ids=lambda c: type(c).__name__)
def test_every_stage_config_survives_its_json_form(config):
    text = json.dumps(dataclasses.asdict(config))
    assert config_from_dict(type(config), json.loads(text)) == config


def test_unknown_and_mistyped_fields_are_errors_naming_them():
    with pytest.raises(UserInputError, match="unknown field.*epochz"):
        config_from_dict(TrainConfig, {"epochz": 3})
    with pytest.raises(UserInputError, match="epochs"):
        config_from_dict(TrainConfig, {"epochs": "three"})


def test_a_replaced_preset_takes_its_own_schedule():
    paper = dataclasses.replace(TrainConfig(), preset="paper").resolved()
    assert paper.optimizer == PRESETS["paper"].schedule["optimizer"] == "sgd"
    assert paper.iterations == 30000
    assert TrainConfig(preset="paper", optimizer="adamw").resolved().optimizer == "adamw"  # a given value stays


def test_help_text_is_the_field_comment():
    comments = field_comments(TrainConfig)
    assert comments["batch_size"] == "pairs per optimizer step"
    assert comments["label_softness"].startswith("soft labels from the commanded velocity")
    flags = {o.flags[0] for o in field_options(CollectConfig)}
    assert {"--v-range", "--w-range", "--forward-m", "--lateral-m", "--step-seconds"} <= flags


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_collect_takes_the_ranges_and_the_grid(tmp_path):
    out, classes = tmp_path / "d.h5", tmp_path / "classes.txt"
    classes.write_text("0.1, 0.0\n0.3, 0.1\n")
    result = run("collect", "--positions", "2", "--pairs", "2", "--image-size", "64x48", "--workers", "1",
                 "--v-range", "0,0.3", "--w-range=-0.1,0.1", "--forward-m", "1.2,2.2", "--lateral-m", "0",
                 "--classes", classes, "--out", out)
    assert result.exit_code == 0, result.output
    import h5py

    with h5py.File(out) as handle:
        stored = json.loads(handle.attrs["config"])
        placements = sorted((g.attrs["forward_m"], g.attrs["lateral_m"]) for g in handle["positions"].values())
        velocity = [g["velocity"][()] for g in handle["positions"].values()]
    assert stored["v_range"] == [0.0, 0.3] and stored["forward_m"] == [1.2, 2.2]
    assert placements == [(1.2, 0.0), (2.2, 0.0)]
    assert all((v[:, 0] <= 0.3).all() and (abs(v[:, 1]) <= 0.1).all() for v in velocity)


def test_a_range_needs_two_values(tmp_path):
    assert_one_line_error(run("collect", "--v-range", "0.5", "--out", tmp_path / "d.h5"), "--v-range", "2")


def test_a_config_file_replays_and_options_override_it(tmp_path, monkeypatch):
    from deeptrack_cli.cli.options import ConfigSource, read_config_file

    path = tmp_path / "config.json"
    path.write_text(json.dumps({"train": {"preset": "tiny", "epochs": 7, "seed": 3}, "provenance": {}}))
    source = ConfigSource(TrainConfig, read_config_file(path, TrainConfig, "train"), {"epochs": 2})
    config = source.build()
    assert (config.preset, config.epochs, config.seed) == ("tiny", 2, 3)


def test_a_broken_config_file_is_one_line(tmp_path):
    path = tmp_path / "config.json"
    path.write_text(json.dumps({"train": {"epochs": 2, "warp": 9}}))
    assert_one_line_error(run("train", "--config", path), "warp")
    path.write_text("not json")
    assert_one_line_error(run("train", "--config", path), "not JSON")


def test_each_mode_is_one_value_the_configs_read():
    """The configs read a mode's facts from its one value; an unknown name is refused in one line."""
    from deeptrack_cli.formats import CONTINUOUS, STOP_AND_GO, mode_of

    assert TrackConfig().policies == mode_of(STOP_AND_GO).track_policies
    assert TrackConfig(mode=CONTINUOUS).scenario == mode_of(CONTINUOUS).track_scenarios[0] == "uniform"
    assert CollectConfig(mode=CONTINUOUS).records_episodes and not CollectConfig().records_episodes
    assert mode_of("pairs") is mode_of(STOP_AND_GO)
    with pytest.raises(UserInputError, match="--mode 'pair' is unknown; use one of stop-and-go, continuous"):
        mode_of("pair")


@pytest.mark.parametrize("mode", ["stop-and-go", "continuous"])
def test_a_track_option_out_of_range_is_refused_in_either_mode(mode):
    """An option the mode does not read is still a bad value, not silently kept in the run's config."""
    with pytest.raises(UserInputError, match="--seconds 0.5 is outside"):
        TrackConfig(mode=mode, seconds=0.5)
    with pytest.raises(UserInputError, match="--steps must be at least 1"):
        TrackConfig(mode=mode, steps=0)
    with pytest.raises(UserInputError, match=f"--scenario 'spiral' is unknown in {mode} mode"):
        TrackConfig(mode=mode, scenario="spiral")
