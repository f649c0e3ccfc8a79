"""Which robots of a frame are half hidden by a nearer one, and so read nearer than they stand.

A detector reads a robot's distance from how it shows: its box's size and where its base meets
the floor. A robot partly behind a nearer one shows a cut box, and the detector reads it about
as near as the robot in front (the robot detector read a half-hidden target 3.4 m away at
2.2 m; docs/training.md). Its bearing is still good. ``doubt_hidden`` marks such a sighting's
distance as ``HIDDEN_RANGE_DOUBT`` times less sure, so the tracker leans on the track's own
prediction for the distance and keeps the bearing.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from deeptrack_cli.perception.record import Box, Sighting

HIDDEN_RANGE_DOUBT = 4.0  # times the usual spread of a half-hidden robot's distance reading
HIDDEN_SHARE = 0.15  # of a box's area a nearer box covers before the robot behind counts as half hidden
NEARER_PX = 2.0  # px lower in the frame a box's bottom must reach to stand nearer (its base meets nearer floor)


def covered_share(behind: Box, front: Box) -> float:
    """The share of ``behind``'s area that ``front`` covers."""
    x0, y0 = max(behind[0], front[0]), max(behind[1], front[1])
    x1 = min(behind[0] + behind[2], front[0] + front[2])
    y1 = min(behind[1] + behind[3], front[1] + front[3])
    area = behind[2] * behind[3]
    return max(x1 - x0, 0.0) * max(y1 - y0, 0.0) / area if area > 0 else 0.0


def half_hidden(robots: Sequence[Sighting]) -> list[bool]:
    """Whether each robot's box is covered at least ``HIDDEN_SHARE`` by the box of a robot nearer in the frame."""
    def hidden(robot: Sighting) -> bool:
        if robot.box is None:
            return False
        bottom = robot.box[1] + robot.box[3]
        return any(other is not robot and other.box is not None and other.box[1] + other.box[3] > bottom + NEARER_PX
                   and covered_share(robot.box, other.box) >= HIDDEN_SHARE for other in robots)
    return [hidden(robot) for robot in robots]


def doubt_hidden(robots: Sequence[Sighting], doubt: float = HIDDEN_RANGE_DOUBT) -> tuple[Sighting, ...]:
    """The robots, each half-hidden one with its distance reading ``doubt`` times less sure."""
    return tuple(dataclasses.replace(robot, range_doubt=max(robot.range_doubt, doubt)) if hidden else robot
                 for robot, hidden in zip(robots, half_hidden(robots), strict=True))
