"""Closed-loop rules: the 'distance' lost reason and the seeded 'uniform' scenario."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from deeptrack_cli.envs.commands import uniform_commands
from deeptrack_cli.envs.stop_and_go import episode_plan
from deeptrack_cli.policies.base import REGISTRY, Action, Policy, register
from deeptrack_cli.track.modes.base import episode_path
from deeptrack_cli.track.modes.stop_and_go import StopAndGo
from deeptrack_cli.track.session import track
from tests.conftest import stop_and_go_spec_of
from tests.test_track import tiny_track

BAND = 0.2


@pytest.fixture
def backwards():
    """A policy that reverses whatever it sees: the distance can only open."""

    @register("test-backwards")
    class Backwards(Policy):
        def act(self, observation, info) -> Action:
            return Action(np.array([-0.2, 0.0]))

    yield "test-backwards"
    REGISTRY.pop("test-backwards", None)


def test_opening_the_distance_beyond_the_band_loses_the_target(learnable_dataset, tmp_path, backwards):
    # The target drives straight away at 0.5 m/s for 2 s steps: it stays in view, but at I2
    # the distance has grown by 1 m, more than BAND of any start distance (1..3 m).
    script = tmp_path / "away.txt"
    script.write_text("0.5, 0.0\n" * 4)
    config = tiny_track(learnable_dataset, tmp_path / "t", scenario="file", scenario_file=str(script),
                        policies=(backwards, "oracle"), episodes=3, steps=4, distance_band=BAND)
    result = track(config)  # one worker: the policy registered here is known in this process
    with open(tmp_path / "t" / "track.csv") as handle:
        reasons = {(row["policy"], row["episode"]): row["lost_reason"] for row in csv.DictReader(handle)}
    assert {reasons[(backwards, str(i))] for i in range(3)} == {"distance"}
    assert all(row["steps_tracked"] == 0 and row["success"] == 0.0 for row in result.episodes[backwards])
    # copying the command closes the gap before the distance is judged: never lost
    assert {reasons[("oracle", str(i))] for i in range(3)} == {""}
    assert result.summary["oracle"]["success"]["mean"] == 1.0

    for k in range(3):
        episode = StopAndGo.load(episode_path(tmp_path / "t", backwards, k)).episode
        assert episode.lost_reason == "distance" and episode.lost_at == 1
        start = math.hypot(*episode.placement)
        assert math.hypot(*episode.relative[-1][:2]) - start > BAND * start
        assert episode.predicted == [None] and len(episode.relative) == 1  # stopped at the step it was lost
    for k in range(3):
        episode = StopAndGo.load(episode_path(tmp_path / "t", "oracle", k)).episode
        start = math.hypot(*episode.placement)
        assert episode.lost_reason is None and len(episode.relative) == 4
        assert all(abs(math.hypot(*rel[:2]) - start) <= BAND * start for rel in episode.relative)


def test_a_wide_band_keeps_what_a_narrow_one_loses(learnable_dataset, tmp_path):
    """'still' under a slow straight target: lost by distance with a narrow band, not with a wide one."""
    script = tmp_path / "slow.txt"
    script.write_text("0.2, 0.0\n")  # 0.4 m in a 2 s step: 13..40 % of the start distance
    narrow = track(tiny_track(learnable_dataset, tmp_path / "narrow", scenario="file", scenario_file=str(script),
                              policies=("still",), episodes=2, steps=1, distance_band=0.1))
    wide = track(tiny_track(learnable_dataset, tmp_path / "wide", scenario="file", scenario_file=str(script),
                            policies=("still",), episodes=2, steps=1, distance_band=0.9))
    assert [row["lost_reason"] for row in narrow.episodes["still"]] == ["distance", "distance"]
    assert [row["lost_reason"] for row in wide.episodes["still"]] == ["", ""]
    assert [row["success"] for row in wide.episodes["still"]] == [1.0, 1.0]


# -- the uniform scenario ------------------------------------------------------------------


def runs(commands: np.ndarray) -> list[int]:
    """Lengths of the runs of equal consecutive commands."""
    change = np.flatnonzero(np.any(np.diff(commands, axis=0) != 0, axis=1)) + 1
    edges = [0, *change.tolist(), len(commands)]
    return [b - a for a, b in zip(edges[:-1], edges[1:], strict=True)]


@pytest.mark.parametrize("hold", [(1, 1), (2, 5), (3, 3)])
def test_uniform_commands_lie_in_the_ranges_and_are_held(hold):
    v_range, w_range = (0.0, 0.5), (-0.3, 0.3)
    commands = uniform_commands(np.random.default_rng(4), 3000, v_range, w_range, hold)
    assert commands.shape == (3000, 2) and commands.dtype == np.float64
    v, w = commands.T
    assert np.all((v > v_range[0]) & (v <= v_range[1]))  # v = 0 is not a command: the low end is excluded
    assert np.all((w >= w_range[0]) & (w <= w_range[1]))
    lengths = runs(commands)
    assert all(hold[0] <= n <= hold[1] for n in lengths[:-1])
    assert 1 <= lengths[-1] <= hold[1]  # the last hold is cut at the episode's end
    assert set(lengths[:-1]) == set(range(hold[0], hold[1] + 1))  # every hold length occurs
    held = commands[np.r_[0, np.cumsum(lengths)[:-1]]]  # one row per drawn command
    assert len(np.unique(held, axis=0)) == len(held)  # each draw is fresh
    # spread over the whole ranges, not one corner of them
    assert v.min() < 0.05 and v.max() > 0.45 and w.min() < -0.25 and w.max() > 0.25
    assert abs(np.mean(held[:, 1])) < 0.03 and abs(np.mean(held[:, 0]) - 0.25) < 0.03


def test_uniform_commands_are_the_same_for_a_seed_and_differ_between_seeds():
    def draw(seed):
        return uniform_commands(np.random.default_rng(seed), 200, (0.0, 0.5), (-0.3, 0.3), (1, 4))

    np.testing.assert_array_equal(draw(3), draw(3))
    assert not np.array_equal(draw(3), draw(4))


def test_uniform_episodes_are_seeded_by_seed_and_episode(tiny_dataset, tmp_path):
    config = tiny_track(tiny_dataset, tmp_path / "t", scenario="uniform", steps=40, hold_min=2, hold_max=3)
    spec = stop_and_go_spec_of(config)
    collect = spec.collect
    first = episode_plan(spec, config.seed, 0).commands
    again = episode_plan(spec, config.seed, 0).commands
    other = episode_plan(spec, config.seed, 1).commands
    reseeded = episode_plan(spec, 1, 0).commands
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other) and not np.array_equal(first, reseeded)
    assert first.shape == (40, 2)
    (v_lo, v_hi), (w_lo, w_hi) = collect.v_range, collect.w_range
    assert np.all((first[:, 0] > v_lo) & (first[:, 0] <= v_hi) & (first[:, 1] >= w_lo) & (first[:, 1] <= w_hi))
    assert all(2 <= n <= 3 for n in runs(first)[:-1])
    # not class velocities: the uniform scenario leaves the class table
    classes = np.asarray(collect.classes)
    assert not any(np.any(np.all(np.isclose(row, classes), axis=1)) for row in first)
