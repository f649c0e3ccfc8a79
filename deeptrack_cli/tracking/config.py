"""What a tracker is told: its constants (``TrackerConfig``) and which robot is the target (``TargetChoice``).

Every constant of the tracker lives here, with its unit and why it has its value, so a run folder
that records the config records the tracker. Both dataclasses are frozen and check themselves when
made: a bad value is refused at once with one line naming the field, its value and the range it
may take, rather than showing later as a track that never starts or never ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from deeptrack_cli.perception.record import Box

CHI2_2DOF_999 = 13.816  # the 0.999 quantile of chi-square with 2 degrees of freedom

# (low, high, low is allowed): each numeric field's allowed range; high is always allowed
_RANGES: dict[str, tuple[float, float, bool]] = {
    "high_score": (0.0, 1.0, False),
    "low_score": (0.0, 1.0, True),
    "gate": (0.0, math.inf, False),
    "confirm_hits": (1, math.inf, True),
    "end_after_seconds": (0.0, math.inf, False),
    "tentative_end_after_seconds": (0.0, math.inf, False),
    "target_end_after_seconds": (0.0, math.inf, False),
    "range_m": (0.0, math.inf, False),
    "range_fraction": (0.0, math.inf, True),
    "bearing_deg": (0.0, 90.0, False),
    "speed_sd": (0.0, math.inf, False),
    "heading_deg": (0.0, 180.0, False),
    "turn_rate_sd": (0.0, math.inf, False),
    "birth_speed_sd": (0.0, math.inf, False),
    "birth_turn_rate_sd": (0.0, math.inf, False),
    "min_speed": (0.0, math.inf, False),
    "accel": (0.0, math.inf, False),
    "turn_accel": (0.0, math.inf, False),
    "turn_decay_seconds": (0.0, math.inf, False),
    "likelihood_cost": (0, 1, True),
    "confirmed_first": (0, 1, True),
}


def _range_text(low: float, high: float, low_allowed: bool) -> str:
    opening = "[" if low_allowed else "("
    closing = "]" if math.isfinite(high) else ")"
    return f"{opening}{low:g}, {high:g}{closing}"


def _check_range(name: str, value: float, low: float, high: float, low_allowed: bool) -> None:
    number = isinstance(value, int | float) and not isinstance(value, bool) and not math.isnan(value)
    if not (number and (value >= low if low_allowed else value > low) and value <= high):
        raise ValueError(f"TrackerConfig.{name} = {value!r} is outside the allowed range "
                         f"{_range_text(low, high, low_allowed)}")


@dataclass(frozen=True)
class TrackerConfig:
    """The many-robot tracker's constants (the module's text)."""

    # two-stage assignment, as ByteTrack's: confident sightings first, then the weak ones
    high_score: float = 0.5  # a sighting at or above this score is confident: it may start a track
    low_score: float = 0.1  # a sighting below this score is ignored; between the two it only extends a track
    gate: float = CHI2_2DOF_999  # squared Mahalanobis distance in (distance, bearing) beyond which a pair is refused
    likelihood_cost: int = 0  # 1: a pair costs its negative log-likelihood (the distance favours unsure tracks)
    confirmed_first: int = 0  # 1: tentative tracks take only the confident sightings confirmed ones left

    # a track's life
    confirm_hits: int = 3  # matches (its first sighting included) that confirm a tentative track
    end_after_seconds: float = 2.0  # s without a match that end a confirmed track (longer than a robot's usual hiding)
    tentative_end_after_seconds: float = 0.5  # s without a match that end a tentative track (a passing false alarm)
    target_end_after_seconds: float = 5.0  # s without a match that end the target's track (it is coasted longer)

    # a sighting's spread about the truth
    range_m: float = 0.15  # m, of a distance reading, plus ...
    range_fraction: float = 0.05  # ... this fraction of the distance
    bearing_deg: float = 3.0  # of a bearing reading
    speed_sd: float = 0.1  # m/s, of a sighting's speed (the truth's and the networks' v)
    heading_deg: float = 30.0  # of a sighting's heading (a network's is poor: the TurtleBot is nearly round)
    turn_rate_sd: float = 0.3  # rad/s, of a sighting's turn rate (as the target filter's)

    # a new track's unknown motion, when its first sighting carries none (an OpenCV detection)
    birth_speed_sd: float = 0.5  # m/s, of each velocity component (a TurtleBot drives at most about this fast)
    birth_turn_rate_sd: float = 0.5  # rad/s, of the turn rate
    min_speed: float = 0.05  # m/s: the across-heading spread of a velocity reading is taken at least at this speed

    # the motion model's process noise
    accel: float = 0.3  # m/s^2, a robot's acceleration (white noise)
    turn_accel: float = 0.5  # rad/s^2, a robot's angular acceleration (white noise)
    turn_decay_seconds: float = 2.0  # s: predict_paths' turn rate fades as exp(-t / this); inf keeps it constant

    def __post_init__(self) -> None:
        for field in fields(self):
            _check_range(field.name, getattr(self, field.name), *_RANGES[field.name])
        if self.low_score > self.high_score:
            raise ValueError(f"TrackerConfig.low_score = {self.low_score!r} is outside the allowed range "
                             f"[0, high_score = {self.high_score:g}]")
        if self.target_end_after_seconds < self.end_after_seconds:
            raise ValueError(f"TrackerConfig.target_end_after_seconds = {self.target_end_after_seconds!r} is outside "
                             f"the allowed range [end_after_seconds = {self.end_after_seconds:g}, inf)")
        if not isinstance(self.confirm_hits, int):
            raise ValueError(f"TrackerConfig.confirm_hits = {self.confirm_hits!r} is outside the allowed range "
                             "of whole numbers [1, inf)")
        for name in ("likelihood_cost", "confirmed_first"):
            if getattr(self, name) not in (0, 1) or not isinstance(getattr(self, name), int):
                raise ValueError(f"TrackerConfig.{name} = {getattr(self, name)!r} is outside the allowed range "
                                 "{0, 1}")


@dataclass(frozen=True)
class TargetChoice:
    """Which robot of the first frame is the target: nearest a bearing, or the best overlap with a box.

    With neither (``TargetChoice()``, or no choice at all) the target is the robot nearest the image's
    centre. ``check`` compares the choice with the camera, once its frame size and view are known.
    """

    bearing: float | None = None  # rad, positive left: the sighting nearest this bearing
    box: Box | None = None  # (x, y, width, height) px: the sighting whose box overlaps this one most (IoU)

    def __post_init__(self) -> None:
        if self.bearing is not None and self.box is not None:
            raise ValueError(f"TargetChoice takes a bearing or a box, not both (bearing={self.bearing}, "
                             f"box={self.box})")
        if self.bearing is not None and not math.isfinite(self.bearing):
            raise ValueError(f"TargetChoice.bearing = {self.bearing} is outside the allowed range of finite radians")

    def check(self, width: int, height: int, hfov_deg: float) -> None:
        """Refuse a box outside a ``width`` x ``height`` px frame, or a bearing outside a ``hfov_deg`` view."""
        if not 0.0 < hfov_deg < 180.0:
            raise ValueError(f"hfov_deg = {hfov_deg} is outside the allowed range (0, 180)")
        if self.bearing is not None:
            half = math.radians(hfov_deg) / 2
            if abs(self.bearing) > half:
                raise ValueError(f"TargetChoice.bearing = {self.bearing:.4g} rad is outside the field of view "
                                 f"[{-half:.4g}, {half:.4g}] rad")
        if self.box is not None:
            x, y, w, h = self.box
            if w <= 0 or h <= 0 or x < 0 or y < 0 or x + w > width or y + h > height:
                raise ValueError(f"TargetChoice.box = {self.box} is outside the frame: x, y >= 0, width and height "
                                 f"> 0, x + width <= {width}, y + height <= {height}")


# The tracker on the robot detector's output (model/detector.py): its sightings under 0.2 are mostly second peaks
# beside a robot already found, so they are not taken even to extend a track. Chosen on the tuning seed 1000's
# `ambiguous` recording (8 episodes x 60 s: the target's ID switches 2 at the default 0.1, 1 at 0.2, 14 at 0.3;
# docs/training.md, "The robot detector"); the detector-follower and `evaluate` of a detector use it. A pair costs
# its likelihood and tentative tracks wait for what the confirmed ones leave: on the tuning seed's 12 x 60 s
# `ambiguous` recording a track born beside the target took its sightings while the target's own track coasted
# onto a distractor; every switch 27 -> 14, the target's 5 -> 3 (on seed 502's held-out recording 6 -> 0)
DETECTOR_TRACKER = TrackerConfig(low_score=0.2, likelihood_cost=1, confirmed_first=1)
# the pair network follower's (policies/follower.py): its distance reading is within about 0.05 m in the
# empty room, and a track held to the default 0.15 m + 5 % lagged the target by 0.2-0.3 m; with the readings' own
# spread the distance kept 0.08 m off the standoff (tuning seed, empty, 6 x 30 s). The law's feedback is on the
# newest reading (NETWORK_PLANNER), so the track gives the target's motion: at the default acceleration, steadier
# than at 1.0 m/s^2 (which kept the planner's distance 0.01 m nearer), the law kept all 40 of the tuning seed's
# `circle` and `figure8` episodes (at 1.0: 40 and 39; docs/worlds.md)
NETWORK_TRACKER = TrackerConfig(range_m=0.05, range_fraction=0.02)
