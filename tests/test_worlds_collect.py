"""Collections and DAgger in the drawn worlds: deterministic files that name their world, rooms of
their own stream, placements clear of obstacles, distractors that never touch the pair, resume,
and one-line refusals of bad world options."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import shutil

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.configs.world import WorldSpec, stored_world
from deeptrack_cli.data.collect import collect, write_shard
from deeptrack_cli.data.episodes.layout import DISTRACTORS, ROBOT_COUNTS, ROBOT_LABELS
from deeptrack_cli.data.episodes.reader import open_episodes
from deeptrack_cli.data.episodes.record import write_episode_shard
from deeptrack_cli.data.layout import PAIR_LABELS
from deeptrack_cli.data.protocol import frame_labels
from deeptrack_cli.data.robot_labels import ROBOT_COLUMNS
from deeptrack_cli.data.shards import CONFIG_NAME, parts_folder
from deeptrack_cli.envs.pair_protocol import PairProtocolEnv
from deeptrack_cli.envs.pair_world import PAIR_CLEARANCE, ROBOT_KEEP, clearances, pair_world
from deeptrack_cli.files import write_json
from deeptrack_cli.sim.silhouette import Silhouettes
from tests.conftest import tiny_config
from tests.test_collect import assert_same_data as assert_same_pairs
from tests.test_collect_cli import assert_one_line_error
from tests.test_episode_collect import assert_same_data as assert_same_episodes
from tests.test_episode_collect import episode_config

runner = CliRunner()
AMBIGUOUS = WorldSpec("ambiguous")


def pair_config(out, **changes):
    return tiny_config(out, positions=2, pairs=6, world=AMBIGUOUS, **changes)


@pytest.fixture(scope="module")
def drawn_pairs(tmp_path_factory):
    out = tmp_path_factory.mktemp("drawn-pairs") / "pairs.h5"
    collect(pair_config(out))
    return out


@pytest.fixture(scope="module")
def drawn_episodes(tmp_path_factory):
    out = tmp_path_factory.mktemp("drawn-episodes") / "follow.h5"
    collect(dataclasses.replace(episode_config(out, episodes=2), world=AMBIGUOUS))
    return out


def stored_config(path) -> dict:
    with h5py.File(path, "r") as handle:
        return json.loads(handle.attrs["config"])


# -- pairs --------------------------------------------------------------------------------------

def test_a_drawn_pair_collection_is_the_same_every_time_and_names_its_world(drawn_pairs, tmp_path, tiny_dataset):
    again = tmp_path / "again.h5"
    collect(pair_config(again))
    assert_same_pairs(drawn_pairs, again)
    assert stored_world(stored_config(drawn_pairs)) == AMBIGUOUS
    assert "world" not in stored_config(tiny_dataset)  # the empty world's files are as they were
    with h5py.File(drawn_pairs, "r") as drawn, h5py.File(tiny_dataset, "r") as empty:
        assert not np.array_equal(drawn["positions/00/image1"][0], empty["positions/00/image1"][0])
    result = runner.invoke(app, ["info", str(drawn_pairs), "--check"])
    assert result.exit_code == 0, result.output
    assert "ambiguous: a drawn room, 6 obstacles, 2 distractors that look like the target" in result.output


def test_drawn_placements_never_overlap_obstacles(drawn_pairs):
    config = pair_config("unused")
    with h5py.File(drawn_pairs, "r") as handle:
        for position in range(config.positions):
            room = pair_world(config, position, config.seed).room
            group = handle[f"positions/{position:02d}"]
            for name in ("follower_pose", "target_pose_before", "target_pose_after"):
                poses = group[name][()].astype(np.float64)
                assert clearances(room, poses[:, :2]).min() >= PAIR_CLEARANCE - 0.02, name
            assert group["target_visible"][()].mean() > 0.5  # the target stays in sight, mostly


def test_distractors_drive_through_the_pair_protocol_and_never_touch_the_pair():
    from deeptrack_cli.envs.pair_protocol import PairProtocolEnv

    config = tiny_config("unused", positions=1, pairs=8, world=WorldSpec("ambiguous", distractors=4))
    env = PairProtocolEnv(config)
    env.reset(seed=3, options={"episode": 0})
    scene, nearest, moved = env.scene, [math.inf], [0.0]
    advance = scene.advance

    def watched(seconds: float) -> None:
        before = [robot.pose()[:2] for robot in scene.distractors]
        advance(seconds)
        for robot, start in zip(scene.distractors, before, strict=True):
            moved[0] += float(np.hypot(*(robot.pose()[:2] - start)))
            for pair_robot in (scene.follower, scene.target):
                nearest[0] = min(nearest[0], float(np.hypot(*(robot.pose()[:2] - pair_robot.pose()[:2]))))

    scene.advance = watched
    for _ in range(config.pairs_per_position):
        env.step(env.command)  # the copy policy's answer
        assert scene.touched_by(scene.follower) is None and scene.touched_by(scene.target) is None
    env.close()
    assert moved[0] > 1.0  # they drive their own paths
    assert nearest[0] > ROBOT_KEEP - 0.15  # and keep away from both robots (touching is 0.36 m)


def test_each_pair_frame_labels_the_robots_whose_pixels_it_shows():
    """In a drawn world with distractors: a robot of the scene is labelled in a frame of the pair exactly when
    its own pixels are in that frame, so none out of the field of view is; the target with identity 0."""
    config = tiny_config("unused", positions=1, pairs=8, world=WorldSpec("ambiguous", distractors=4))
    hfov = math.radians(config.sim.camera.hfov_deg)
    env, silhouettes = PairProtocolEnv(config), Silhouettes(config.sim)
    env.reset(seed=0, options={"episode": 0})
    unseen, distractors_seen = 0, 0
    for _ in range(config.pairs_per_position):
        step = env.pair
        for ids, robots in ((step.ids1, step.robots1), (step.ids2, step.robots2)):
            rows = np.asarray(frame_labels(env.scene, ids, robots, silhouettes)).reshape(-1, len(ROBOT_COLUMNS))
            shown = [robot.identity for robot in robots if (ids == robot.body).any()]
            assert rows[:, 0].tolist() == shown and robots[0].identity == 0 and robots[0].body == env.scene.target.body
            outside = [robot for robot in robots if abs(math.atan2(robot.relative[1], robot.relative[0]))
                       > hfov / 2 + math.radians(15)]  # the body's edge may show past its centre's bearing
            assert not {robot.identity for robot in outside} & set(shown)
            unseen += len(outside)
            distractors_seen += int((rows[:, 0] > 0).sum())
        env.step(env.command)
    env.close()
    silhouettes.close()
    assert unseen and distractors_seen, "four distractors should stand both outside and inside the view"


def test_a_drawn_pair_collection_keeps_its_robot_labels(drawn_pairs):
    with h5py.File(drawn_pairs, "r") as handle:
        width, height = (int(v) for v in handle.attrs["image_size"])
        for group in handle["positions"].values():
            for labels, counts in PAIR_LABELS:
                rows, per_pair = group[labels][()], group[counts][()]
                assert per_pair.shape == group["label"].shape and rows.shape == (per_pair.sum(), len(ROBOT_COLUMNS))
                column = {name: rows[:, k] for k, name in enumerate(ROBOT_COLUMNS)}
                assert np.all((column["visible_share"] > 0) & (column["visible_share"] <= 1))
                assert np.all(column["box_x"] >= 0) and np.all(column["box_x"] + column["box_width"] <= width)
                assert np.all(column["box_y"] >= 0) and np.all(column["box_y"] + column["box_height"] <= height)
    result = runner.invoke(app, ["info", str(drawn_pairs)])
    assert result.exit_code == 0 and "robot labels    " in result.output and "partly hidden" in result.output


def test_a_resumed_drawn_pair_collection_equals_an_uninterrupted_one(drawn_pairs, tmp_path):
    out = tmp_path / "resumed.h5"
    config = pair_config(out)
    parts = parts_folder(out)
    parts.mkdir()
    write_json(parts / CONFIG_NAME, config.to_dict())
    write_shard(config, 1, parts)  # position 1 finished before the interruption
    assert collect(config).positions_resumed == 1
    assert_same_pairs(drawn_pairs, out)


# -- continuous ---------------------------------------------------------------------------------

def test_a_drawn_continuous_collection_is_the_same_every_time_and_keeps_its_distractors(drawn_episodes, tmp_path):
    again = tmp_path / "again.h5"
    collect(dataclasses.replace(episode_config(again, episodes=2), world=AMBIGUOUS))
    assert_same_episodes(drawn_episodes, again)
    with h5py.File(drawn_episodes, "r") as a, h5py.File(again, "r") as b:
        for name in a["episodes"]:
            episode = a["episodes"][name]
            assert episode[DISTRACTORS].shape == (episode["frames"].shape[0], 2, 3)
            np.testing.assert_array_equal(episode[DISTRACTORS][()], b["episodes"][name][DISTRACTORS][()])
    assert stored_world(stored_config(drawn_episodes)) == AMBIGUOUS
    result = runner.invoke(app, ["info", str(drawn_episodes), "--check"])
    assert result.exit_code == 0, result.output
    assert "world           ambiguous" in result.output


def test_every_robot_seen_is_labelled_frame_by_frame(drawn_episodes, tmp_path):
    """The labels of a detector (issue 42): each frame's robots from the segmentation, their place the truth's."""
    hfov = math.radians(CameraConfig().hfov_deg)
    distractors_seen = 0
    with h5py.File(drawn_episodes, "r") as handle:
        width, height = (int(v) for v in handle.attrs["image_size"])
        for episode in handle["episodes"].values():
            counts, rows = episode[ROBOT_COUNTS][()], episode[ROBOT_LABELS][()]
            assert counts.shape == episode["visible"].shape and rows.shape == (counts.sum(), len(ROBOT_COLUMNS))
            frame_of = np.repeat(np.arange(len(counts)), counts)
            column = {name: rows[:, k] for k, name in enumerate(ROBOT_COLUMNS)}
            target = column["identity"] == 0
            # the target is labelled exactly in the frames that show its pixels, where the truth puts it
            np.testing.assert_array_equal(np.isin(np.arange(len(counts)), frame_of[target]), episode["visible"][()])
            truth = episode["target_relative"][()][frame_of[target]]
            np.testing.assert_allclose(np.stack([column["forward"], column["left"]], 1)[target], truth[:, :2],
                                       atol=1e-5)
            # a distractor's row is that distractor's true place; none is labelled outside the field of view
            others = episode[DISTRACTORS][()]
            k = column["identity"][~target].astype(int) - 1
            place = others[frame_of[~target], k, :2]
            np.testing.assert_allclose(np.stack([column["forward"], column["left"]], 1)[~target], place, atol=1e-5)
            bearings = np.abs(np.arctan2(rows[:, 7], rows[:, 6]))
            assert np.all(bearings < hfov / 2 + math.radians(15))  # the body's edge may show past the centre's
            assert np.all(column["pixels"] >= 1)
            assert np.all((column["visible_share"] > 0) & (column["visible_share"] <= 1))
            assert np.all(column["pixels"] <= column["box_width"] * column["box_height"])
            assert np.all(column["box_x"] >= 0) and np.all(column["box_x"] + column["box_width"] <= width)
            assert np.all(column["box_y"] >= 0) and np.all(column["box_y"] + column["box_height"] <= height)
            distractors_seen += int((~target).sum())
    assert distractors_seen, "the ambiguous world's look-alikes should be seen now and then"
    result = runner.invoke(app, ["info", str(drawn_episodes)])
    assert result.exit_code == 0 and "robot labels" in result.output and "partly hidden" in result.output


def test_a_file_recorded_before_the_labels_still_reads_and_says_so(drawn_episodes, tmp_path):
    older = tmp_path / "older.h5"
    shutil.copy(drawn_episodes, older)
    with h5py.File(older, "a") as handle:
        for episode in handle["episodes"].values():
            for name in (ROBOT_LABELS, ROBOT_COUNTS):
                del episode[name]
    result = runner.invoke(app, ["info", str(older), "--check"])
    assert result.exit_code == 0, result.output
    assert "robot labels    none (recorded before" in result.output
    damaged = tmp_path / "damaged.h5"
    shutil.copy(drawn_episodes, damaged)
    with h5py.File(damaged, "a") as handle:
        episode = next(iter(handle["episodes"].values()))
        counts = episode[ROBOT_COUNTS][()]
        del episode[ROBOT_COUNTS]
        episode.create_dataset(ROBOT_COUNTS, data=counts + 1)
    result = runner.invoke(app, ["info", str(damaged), "--check"])
    assert result.exit_code != 0 and f"'{ROBOT_LABELS}' has shape" in result.output + result.stderr


def test_a_collection_draws_its_rooms_from_its_own_stream():
    """Episode k of seed s in a collection is never the room `track --seed s` runs its episode k in."""
    from deeptrack_cli.configs.track import TrackConfig
    from deeptrack_cli.envs.follow import FollowEnv
    from deeptrack_cli.envs.follow_spec import recording_spec, track_spec
    from deeptrack_cli.streams import BENCHMARK, CONTINUOUS_COLLECTION
    from deeptrack_cli.track.scene import scene_config

    recorded = recording_spec(dataclasses.replace(episode_config("unused"), world=AMBIGUOUS))
    track = TrackConfig(mode="continuous", world="ambiguous", image_size="64x48")
    tracked = track_spec(track, scene_config(None, None, "continuous"))
    assert recorded.draw.stream == CONTINUOUS_COLLECTION and tracked.draw.stream == BENCHMARK
    a, b = FollowEnv(recorded), FollowEnv(tracked)
    for episode in range(3):
        first_a, _ = a.reset(seed=0, options={"episode": episode})
        first_b, _ = b.reset(seed=0, options={"episode": episode})
        assert a.world.world.layout.look != b.world.world.layout.look
        assert a.world.world.layout.obstacles != b.world.world.layout.obstacles
        assert not np.array_equal(first_a["image"], first_b["image"])
    a.close()
    b.close()


def test_a_resumed_drawn_continuous_collection_equals_an_uninterrupted_one(drawn_episodes, tmp_path):
    out = tmp_path / "resumed.h5"
    config = dataclasses.replace(episode_config(out, episodes=2), world=AMBIGUOUS)
    parts = parts_folder(out)
    parts.mkdir()
    write_json(parts / CONFIG_NAME, config.to_dict())
    write_episode_shard(config, 1, parts)
    assert collect(config).positions_resumed == 1
    assert_same_episodes(drawn_episodes, out)


# -- DAgger -------------------------------------------------------------------------------------

def _tiny_dagger(tiny_episodes, out, *args):
    """One round of a tiny DAgger run (1 episode of 2 s a world, 1 epoch) into ``out``, with ``args`` added."""
    settings = out.parent / "dagger.json"
    settings.write_text(json.dumps({"rounds": 1, "episodes": 1, "seconds": 2.0, "round_epochs": 1, "eval_episodes": 1,
                                    "eval_seconds": 2.0, "workers": 1, "expert_share": 0.0,
                                    "train": {"preset": "follower-tiny", "epochs": 1, "batch_size": 8}}))
    return runner.invoke(app, ["dagger", "--config", str(settings), "--data", str(tiny_episodes), "--out", str(out),
                               *args])


def test_dagger_records_and_evaluates_in_the_world_named(tiny_episodes, tmp_path):
    out = tmp_path / "d"
    result = _tiny_dagger(tiny_episodes, out, "--world", "single", "--obstacles", "3")
    assert result.exit_code == 0, result.output
    world = WorldSpec("single", obstacles=3)
    assert stored_world(stored_config(out / "round_1" / "episodes.h5")) == world
    evaluated = json.loads((out / "round_1" / "eval" / "config.json").read_text())["track"]
    assert WorldSpec.of(evaluated["world"]) == world
    assert stored_world(json.loads((out / "config.json").read_text())["dagger"]) == world


def test_dagger_with_several_worlds_records_and_judges_each_round_in_every_one(tiny_episodes, tmp_path):
    out = tmp_path / "d"
    result = _tiny_dagger(tiny_episodes, out, "--worlds", "single,empty")
    assert result.exit_code == 0, result.output
    single, empty = out / "round_1" / "episodes_single.h5", out / "round_1" / "episodes_empty.h5"
    assert stored_world(stored_config(single)) == WorldSpec("single")
    assert stored_world(stored_config(empty)) == WorldSpec()
    assert stored_config(single)["seed"] != stored_config(empty)["seed"]  # each world its own plans and rooms
    with open_episodes(tiny_episodes) as first, open_episodes(out / "round_1" / "aggregate.h5") as aggregate:
        assert len(aggregate["episodes"]) == len(first["episodes"]) + 2  # the first file's and one of each world
    for r in (0, 1):
        evaluated = json.loads((out / f"round_{r}" / "eval_single" / "config.json").read_text())["track"]
        assert WorldSpec.of(evaluated["world"]) == WorldSpec("single")
        assert (out / f"round_{r}" / "eval_empty" / "track.json").is_file()
    rows = list(csv.DictReader((out / "rounds.csv").open()))
    for row in rows:
        assert float(row["success"]) == pytest.approx((float(row["success_single"]) + float(row["success_empty"])) / 2)
    header = next(line for line in result.output.splitlines() if line.startswith("round  episodes"))
    assert header.split()[-2:] == ["single", "empty"]


# -- bad input ----------------------------------------------------------------------------------

@pytest.mark.parametrize(("args", "words"), [
    (("--world", "nowhere"), ("--world 'nowhere'", "empty, single, distracted, ambiguous")),
    (("--world", "single", "--obstacles", "13"), ("--obstacles 13", "largest that fits is 12")),
    (("--distractors", "9"), ("--distractors must be 0..6",)),
    (("--distractor-look", "plaid"), ("--distractor-look 'plaid'", "same, other")),
    (("--mode", "continuous", "--world", "single", "--obstacles", "40"), ("--obstacles 40",)),
    (("--mode", "continuous", "--distractors", "-1"), ("--distractors must be",)),
])
def test_bad_world_options_of_collect_get_one_line_and_write_nothing(tmp_path, args, words):
    out = tmp_path / "sub" / "f.h5"
    result = runner.invoke(app, ["collect", "--image-size", "64x48", "--positions", "2", "--pairs", "4",
                                 "--out", str(out), *args])
    assert_one_line_error(result, *words)
    assert not (tmp_path / "sub").exists()


@pytest.mark.parametrize(("args", "words"), [
    (("--world", "nowhere"), ("--world 'nowhere'",)),
    (("--world", "single", "--obstacles", "13"), ("--obstacles 13", "largest that fits is 12")),
    (("--worlds", "single,nowhere"), ("--worlds 'nowhere'", "empty, single")),
    (("--worlds", "single,single"), ("names a world twice",)),
    (("--worlds", "single", "--world", "ambiguous"), ("--worlds and --world", "give one of them")),
])
def test_bad_world_options_of_dagger_get_one_line_and_write_nothing(tiny_episodes, tmp_path, args, words):
    out = tmp_path / "d"
    result = runner.invoke(app, ["dagger", "--data", str(tiny_episodes), "--out", str(out), *args])
    assert_one_line_error(result, *words)
    assert not out.exists()
