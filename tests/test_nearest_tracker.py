"""The tracker's ablation: each robot the sighting nearest where it was last seen, standing still."""

from __future__ import annotations

import numpy as np
import pytest

from deeptrack_cli.perception.record import TRUTH, Perception, Sighting
from deeptrack_cli.tracking import TrackerConfig
from deeptrack_cli.tracking.nearest import NEAREST_REACH, NearestSighting

DT = 0.1


def frame(k: int, *places: tuple[float, float]) -> Perception:
    return Perception(k * DT, tuple(Sighting(f, lt, 0.9, TRUTH, identity=i) for i, (f, lt) in enumerate(places)))


def test_a_moving_robot_s_track_stands_where_it_was_last_seen_with_no_velocity():
    tracker = NearestSighting(TrackerConfig(confirm_hits=1))
    for k in range(10):
        tracker.step(frame(k, (2.0 + 0.05 * k, 0.0)), (0.0, 0.0), DT)
    target = tracker.target
    assert target.position() == pytest.approx([2.45, 0.0])
    assert target.speed() == 0.0
    path = tracker.predict_paths([target], 1.0, 0.1)[0]
    assert np.allclose(path, [2.45, 0.0])  # predicted still


def test_the_target_takes_the_nearest_sighting_first_and_none_beyond_the_reach():
    tracker = NearestSighting(TrackerConfig(confirm_hits=1))
    tracker.step(frame(0, (2.0, 0.0)), (0.0, 0.0), DT)
    target = tracker.target
    # a look-alike nearer the target's last place than the target itself: the ablation takes it (no motion model)
    tracker.step(frame(1, (2.6, 0.0), (2.0, 0.3)), (0.0, 0.0), DT)
    assert target.matched and target.position() == pytest.approx([2.0, 0.3])
    tracker.step(frame(2, (2.0 + NEAREST_REACH + 0.4, 0.3)), (0.0, 0.0), DT)
    assert not target.matched and target.position() == pytest.approx([2.0, 0.3])
