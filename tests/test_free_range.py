"""The follower's way round obstacles: the true free-range scan, its memory, the look-ahead on it,
the scan a drawn world's collection keeps, the head that learns it and the follower that drives on it."""

from __future__ import annotations

import dataclasses
import math

import h5py
import numpy as np
import pytest
import torch

from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.episodes.layout import FREE_RANGE_TRUTH
from deeptrack_cli.envs.free_range import MAX_RANGE, bin_bearings, free_ranges
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.follower import Follower
from deeptrack_cli.model.network import FREE_RANGE, FREE_RANGE_BINS, FREE_RANGE_SCALE
from deeptrack_cli.sim.obstacles import Obstacle
from deeptrack_cli.train.follower_tasks import FreeRangeTask
from deeptrack_cli.train.task import Batch, mirror_batch
from tests.test_episode_collect import episode_config
from tests.test_worlds_collect import AMBIGUOUS

HFOV = 60.0
HERE = np.zeros(3)


def box(x, y, half=(0.2, 0.5), yaw=0.0) -> Obstacle:
    return Obstacle("box", x, y, yaw, half, 0.5, (0.8, 0.2, 0.2))


def test_a_box_ahead_is_read_at_its_face_and_the_rest_of_the_view_at_the_walls_or_the_cap():
    scan = free_ranges(HERE, 10.0, [box(2.0, 0.0)], [], HFOV)
    middle = np.abs(bin_bearings(HFOV)) < math.radians(10)
    np.testing.assert_allclose(scan[middle], 1.8, atol=0.01)  # its near face, 0.2 m before its centre
    assert (scan[~middle] > 1.8).all()
    assert scan.max() == MAX_RANGE  # the room's walls lie beyond the cap
    walls = free_ranges(HERE, 1.0, [], [], HFOV)
    np.testing.assert_allclose(walls, 1.0 / np.cos(np.abs(bin_bearings(HFOV)) - math.radians(5 / 3)), atol=1e-6)


def test_a_turned_box_a_pillar_and_a_robot_each_block_their_own_bins():
    pillar = Obstacle("pillar", 1.0, 0.3, 0.0, (0.1, 0.1), 0.5, (0.2, 0.2, 0.8))
    scan = free_ranges(HERE, 10.0, [pillar, box(2.5, -1.0, (0.1, 0.1), math.pi / 4)], [np.array([1.5, 0.0])], HFOV)
    bearings = np.degrees(bin_bearings(HFOV))
    nearest = np.argmin(np.abs(bearings - math.degrees(math.atan2(0.3, 1.0))))
    assert scan[nearest] == pytest.approx(math.hypot(1.0, 0.3) - 0.1, abs=0.03)
    assert scan[np.argmin(np.abs(bearings))] == pytest.approx(1.5 - 0.18, abs=0.01)  # the robot's disc
    corner = np.argmin(np.abs(bearings - math.degrees(math.atan2(-1.0, 2.5))))
    assert scan[corner] == pytest.approx(math.hypot(2.5, 1.0) - 0.1 * math.sqrt(2), abs=0.05)  # its corner


def test_the_mirrored_room_reverses_the_bins():
    obstacles = [box(1.8, 0.4), Obstacle("pillar", 1.2, -0.5, 0.0, (0.15, 0.15), 0.5, (0, 0, 1))]
    mirrored = [dataclasses.replace(o, y=-o.y, yaw=-o.yaw) for o in obstacles]
    robots = [np.array([1.4, 0.2])]
    pose = np.array([0.3, -0.2, 0.1])
    scan = free_ranges(pose, 3.0, obstacles, robots, HFOV)
    back = free_ranges(pose * [1, -1, -1], 3.0, mirrored, [r * [1, -1] for r in robots], HFOV)
    np.testing.assert_allclose(scan, back[::-1], atol=1e-9)


@pytest.fixture(scope="module")
def drawn_episodes(tmp_path_factory):
    out = tmp_path_factory.mktemp("drawn-episodes") / "follow.h5"
    collect(dataclasses.replace(episode_config(out, episodes=2), world=AMBIGUOUS))
    return out


def test_a_drawn_world_collection_keeps_the_true_free_range_of_every_frame(drawn_episodes, tiny_episodes):
    with h5py.File(drawn_episodes, "r") as handle:
        for episode in handle["episodes"].values():
            truth = episode[FREE_RANGE_TRUTH][()]
            assert truth.shape == (episode["frames"].shape[0], FREE_RANGE_BINS)
            assert (truth > 0).all() and (truth <= MAX_RANGE).all()
            assert (truth < MAX_RANGE).any()  # walls, obstacles or robots are in view some of the time
    with h5py.File(tiny_episodes, "r") as handle:  # the empty world keeps none: its files are unchanged
        assert all(FREE_RANGE_TRUTH not in episode for episode in handle["episodes"].values())


def _batch(ranges: np.ndarray) -> Batch:
    n = len(ranges)
    return Batch(np.zeros((n, 4, 4, 3), np.uint8), np.zeros((n, 4, 4, 3), np.uint8), np.zeros(n, np.int64),
                 np.zeros((n, 2), np.float32), free_range=ranges.astype(np.float32))


def test_the_free_range_task_learns_where_the_truth_is_known_and_mirrors_the_bins():
    task = FreeRangeTask(1.0)
    ranges = np.stack([np.linspace(0.5, 3.0, FREE_RANGE_BINS), np.full(FREE_RANGE_BINS, np.nan)])
    batch = _batch(ranges)
    targets = task.targets(batch, torch.device("cpu"))
    exact = {FREE_RANGE: torch.from_numpy(np.nan_to_num(ranges / FREE_RANGE_SCALE)).float()}
    assert float(task.loss(exact, targets)) == pytest.approx(0.0, abs=1e-9)  # the unknown row does not count
    off = {FREE_RANGE: exact[FREE_RANGE] + 0.5}
    assert float(task.loss(off, targets)) > 0.0
    mirrored = mirror_batch(batch, np.array([True, False]), [task])
    np.testing.assert_array_equal(mirrored.free_range[0], ranges[0, ::-1].astype(np.float32))
    assert batch.free_range[0, 0] == pytest.approx(0.5)  # the batch it came from is untouched
    figures = task.evaluate({FREE_RANGE: exact[FREE_RANGE].numpy()}, {"free_range": ranges})
    assert figures["val_free_range_mae_m"] == pytest.approx(0.0, abs=1e-6)


def test_a_follower_takes_a_scan_from_elsewhere_and_refuses_a_bad_one(tiny_follower):
    follower = Follower.load(tiny_follower, standoff=1.0)
    frame = np.zeros((48, 64, 3), np.uint8)
    wall = np.full(FREE_RANGE_BINS, 1.0)  # a wall 1 m ahead across the view
    t = 0.0
    while follower.last_answer is None:  # until the network has its pair, no record and no scan is taken
        follower.act(frame, t, (0.0, 0.0), free_range=wall)
        t += 0.1
    kept = follower.pipeline.map.points
    assert len(kept) > 0 and np.allclose(np.hypot(*kept.T), 1.0, atol=0.1)  # the given scan's, not the network's
    for bad in (np.ones(3), np.full(FREE_RANGE_BINS, np.nan), -np.ones(FREE_RANGE_BINS), "far"):
        before = follower.pipeline.map.points.copy()
        with pytest.raises(ValueError, match="free_range"):
            follower.act(frame, t, (0.0, 0.0), free_range=bad)
        np.testing.assert_array_equal(follower.pipeline.map.points, before)
    assert not Follower.load(tiny_follower, standoff=1.0, avoid=False).pipeline.uses_map  # it plans on open floor


def test_init_from_a_follower_without_the_free_range_head_keeps_every_other_weight(tmp_path):
    from deeptrack_cli.configs.presets import preset_config
    from deeptrack_cli.configs.train import TrainConfig
    from deeptrack_cli.model.checkpoint import save_checkpoint
    from deeptrack_cli.model.network import DeepTrackNet
    from deeptrack_cli.train.trainer import _start_from

    with_head = preset_config("follower-tiny", 8)
    assert FREE_RANGE in with_head.heads
    torch.manual_seed(1)
    old = DeepTrackNet(dataclasses.replace(with_head, heads=tuple(h for h in with_head.heads if h != FREE_RANGE)))
    save_checkpoint(tmp_path / "old.pt", old, classes=[[0.0, 0.0]] * 8)
    torch.manual_seed(2)
    new = DeepTrackNet(with_head)
    fresh = new.free_range.fc[1].weight.detach().clone()
    _start_from(TrainConfig(preset="follower-tiny", init=str(tmp_path / "old.pt")), with_head, new)
    for name, value in old.state_dict().items():
        torch.testing.assert_close(new.state_dict()[name], value)
    torch.testing.assert_close(new.free_range.fc[1].weight, fresh)
    other = DeepTrackNet(dataclasses.replace(with_head, fc_hidden=(32, 16)))
    save_checkpoint(tmp_path / "other.pt", other, classes=[[0.0, 0.0]] * 8)
    with pytest.raises(UserInputError, match="another network"):
        _start_from(TrainConfig(preset="follower-tiny", init=str(tmp_path / "other.pt")), with_head, new)


def test_the_true_free_range_follower_drives_on_the_simulators_scan_in_a_drawn_world(tiny_follower):
    import gymnasium as gym

    from deeptrack_cli.envs.rollout import episode_steps
    from deeptrack_cli.policies import make_policy
    from deeptrack_cli.policies.base import policy_context

    env = gym.make("deeptrack/Follow-v0", world="single", image_size="64x48", seconds=2.0, model=str(tiny_follower))
    policy = make_policy("follower-true-free-range", policy_context(env.unwrapped.follow_spec, str(tiny_follower)))
    assert policy.privileged  # it reads the room, which only a privileged policy is handed
    scans = []
    for world, action in episode_steps(env, policy, seed=1000, episode=0):
        if action is None:
            break
        if policy.perception is None:  # the network gathers its first pair
            continue
        truth = world.world.free_range(world.follow_spec.sim.camera.hfov_deg)
        scans.append(truth)
        np.testing.assert_allclose(policy.perception.free_floor.ranges, truth, atol=1e-6)  # the truth's, not its own
    assert len(scans) > 10 and all(scan.shape == (FREE_RANGE_BINS,) for scan in scans)
    env.close()
