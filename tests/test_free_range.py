"""The follower's way round obstacles: the true free-range scan, its memory, the look-ahead on it,
the scan a drawn world's collection keeps, the head that learns it and the follower that drives on it."""

from __future__ import annotations

import dataclasses
import math

import h5py
import numpy as np
import pytest
import torch

from deeptrack_cli.control.law import TargetEstimate
from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.episodes.layout import FREE_RANGE_TRUTH
from deeptrack_cli.envs.avoidance import SeenPoints, Surroundings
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


def test_kept_hits_move_with_the_follower_and_stay_while_out_of_view():
    seen = Surroundings(HFOV, FREE_RANGE_BINS)
    scan = np.full(FREE_RANGE_BINS, MAX_RANGE)
    scan[5:7] = 2.0  # a wall 2 m straight ahead
    seen.see(scan, t=0.0)
    ahead = seen.points[:, 0].mean()
    seen.move(np.array([0.5, 0.0]), dt=2.0)  # 1 m forward
    assert seen.points[:, 0].mean() == pytest.approx(ahead - 1.0, abs=1e-9)
    seen.move(np.array([0.0, math.pi / 2]), dt=1.0)  # a quarter turn left: the wall is now on the right
    assert (seen.points[:, 1] < -0.9).all()
    seen.see(np.full(FREE_RANGE_BINS, MAX_RANGE), t=1.0)  # nothing ahead now; the wall is out of view
    assert len(seen.points) == 6
    seen.see(np.full(FREE_RANGE_BINS, MAX_RANGE), t=10.0)  # remembered only for a few seconds
    assert len(seen.points) == 0


def test_a_hit_seen_again_as_free_is_dropped_and_one_hidden_behind_a_nearer_one_kept():
    seen = Surroundings(HFOV, FREE_RANGE_BINS)
    far = np.full(FREE_RANGE_BINS, MAX_RANGE)
    far[6] = 2.5
    seen.see(far, t=0.0)
    nearer = np.full(FREE_RANGE_BINS, MAX_RANGE)
    nearer[6] = 1.0  # something came in front of it
    seen.see(nearer, t=0.1)
    assert sorted(np.round(np.hypot(*seen.points.T), 2)) == [1.0] * 3 + [2.5] * 3
    seen.see(np.full(FREE_RANGE_BINS, MAX_RANGE), t=0.2)  # the view is free: both were wrong or moved
    assert len(seen.points) == 0


def test_the_follower_turns_away_from_a_wall_ahead_and_drives_the_law_when_clear():
    seen = Surroundings(HFOV, FREE_RANGE_BINS)
    target = TargetEstimate(1.5, math.radians(10), 0.0, 0.3)
    law = (0.4, 0.1)
    own = np.array([0.4, 0.0])
    seen.see(np.full(FREE_RANGE_BINS, MAX_RANGE), t=0.0)
    assert seen.command(law, own, target, 0.0, 0.0, 1.0) == pytest.approx(law)
    blocked = np.full(FREE_RANGE_BINS, MAX_RANGE)
    blocked[3:9] = 0.45  # a box across the way, 0.45 m ahead
    seen.see(blocked, t=0.1)
    v, w = seen.command(law, own, target, 0.0, 0.0, 1.0)
    assert (v, w) != pytest.approx(law)
    assert abs(w) > abs(law[1]) or v < law[0]


def test_the_clearance_grid_never_claims_more_room_than_the_points_leave_and_is_close_to_the_truth():
    rng = np.random.default_rng(3)
    points = rng.uniform(-2.5, 2.5, size=(200, 2))
    places = rng.uniform(-3.5, 3.5, size=(2000, 2))  # some beyond the grid
    exact = np.hypot(*(places[:, None, :] - points).transpose(2, 0, 1)).min(axis=1)
    read = SeenPoints(points).clearances(places)
    assert (read <= exact + 1e-9).all()
    assert (exact - read)[exact < 0.5].max() < 0.07  # where a clearance is judged, within 7 cm
    assert (exact - read).max() < 0.12
    assert SeenPoints(np.zeros((0, 2))).clearances(places).min() == math.inf
    far = np.array([[4.0, 0.0]])  # beyond the grid only: the exact distance everywhere
    np.testing.assert_allclose(SeenPoints(far).clearances(places), np.hypot(*(places - far).T))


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
    follower.act(frame, 0.0, (0.0, 0.0), free_range=np.full(FREE_RANGE_BINS, 1.0))
    assert len(follower.surroundings.points) == FREE_RANGE_BINS * 3
    for bad in (np.ones(3), np.full(FREE_RANGE_BINS, np.nan), -np.ones(FREE_RANGE_BINS), "far"):
        before = follower.surroundings.points.copy()
        with pytest.raises(ValueError, match="free_range"):
            follower.act(frame, 1.0, (0.0, 0.0), free_range=bad)
        np.testing.assert_array_equal(follower.surroundings.points, before)
    plain = Follower.load(tiny_follower, standoff=1.0, avoid=False)
    plain.act(frame, 0.0, (0.0, 0.0), free_range=np.full(FREE_RANGE_BINS, 1.0))
    assert plain.surroundings is None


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
        truth = world.world.free_range(world.follow_spec.sim.camera.hfov_deg)
        scans.append(truth)
        seen = policy.follower.surroundings
        assert seen is not None and policy.follower.scanned
    assert len(scans) > 10 and all(scan.shape == (FREE_RANGE_BINS,) for scan in scans)
    env.close()
