"""The planner's settings: its horizon, the commands it samples and the weights of its costs."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

INFINITE = ("back_off_below",)  # the settings that may be inf


@dataclass(frozen=True)
class PlannerConfig:
    """Every constant of the planner (planner.py), checked when made."""

    first_seconds: float = 0.5  # s, the first command of a sequence is held this long ...
    second_seconds: float = 2.5  # s, ... then the second: at least 3 s rolled out in all
    turn_first_longest: float = 2.0  # s: sequences that turn on the spot 1 s, 1.5 s, ... this long, then drive
    step_seconds: float = 0.1  # s between the points a rollout is scored at during its first command ...
    second_step_seconds: float = 0.25  # s ... and during its second
    first_speeds: int = 5  # forward speeds of the first command, evenly over the follower's range
    first_turns: int = 9  # turn rates of the first command, evenly over +-w_max
    second_speeds: int = 3
    second_turns: int = 5
    robot_radius: float = 0.18  # m, the follower's footprint
    collision_margin: float = 0.05  # m a rollout must keep beyond touching a wall, obstacle or robot
    clearance: float = 0.55  # m, base centre to the nearest wall or obstacle edge below which clearance costs
    robot_clearance: float = 0.7  # m, base centre to another robot's centre below which closeness costs
    view_margin_deg: float = 5.0  # the target counts as leaving the view this far inside its edge
    band_share: float = 0.8  # of the loss rule's distance band: beyond it the distance costs as a loss
    fade_seconds: float = 2.5  # how fast a later point's cost fades (the target's prediction grows uncertain)
    view_weight: float = 20.0  # per rad^2 beyond the view's edge, a second
    view_budget: float = 0.8  # share of the loss rule's time out of view a rollout may keep the target out
    lost_weight: float = 60.0  # per second of a first run out of view beyond that budget
    hidden_weight: float = 6.0  # per second the target is hidden behind an obstacle
    robot_hidden_weight: float = 0.0  # per second another robot stands in the line of sight to the target
    bearing_weight: float = 2.0  # per rad^2 of the target's bearing, a second (keep it centred)
    distance_weight: float = 8.0  # per (share of the standoff)^2, a second
    terminal_weight: float = 6.0  # per (share of the standoff)^2 of the floor distance to the target at the end
    geodesic_cell: float = 0.2  # m, the cells of the floor distance (geodesic.py)
    view_terminal_weight: float = 0.0  # per (share of the standoff)^2 of the floor distance at the end to a view
    robot_block_radius: float = 0.0  # m: the floor distances go round the other robots' places this far (0: not)
    view_band: float = 0.5  # a view: a place that sees the target from within this share of the standoff of it
    band_weight: float = 40.0  # per second beyond the distance band
    clearance_weight: float = 60.0  # per m^2 inside the clearance, a second
    robot_weight: float = 20.0  # per m^2 inside the robot clearance, a second
    effort_weight: float = 0.05  # per (m/s)^2 and (rad/s)^2, a second
    change_weight: float = 0.5  # per (m/s)^2 and (rad/s)^2 of change from the command driven now
    collision_cost: float = 1.0e4  # a rollout that touches anything
    law_first: int = 0  # 1: drive the law's command while its rollout meets nothing of the map's or the robots'
    # share of the standoff: a sequence backs off only while the target is nearer than this (inf: whenever it is
    # the cheapest; 0: never)
    back_off_below: float = math.inf

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, bool) or not isinstance(value, int | float) or math.isnan(value) or (
                    math.isinf(value) and item.name not in INFINITE):
                raise ValueError(f"planner {item.name} {value!r} is not a finite number")
        positive = ("geodesic_cell", "first_seconds", "second_seconds", "step_seconds", "second_step_seconds",
                    "robot_radius", "fade_seconds")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"planner {name} {getattr(self, name)} must be positive")
        if self.law_first not in (0, 1) or not isinstance(self.law_first, int):
            raise ValueError(f"planner law_first {self.law_first!r} is not 0 or 1 (1: the law first)")
        if not self.back_off_below >= 0:
            raise ValueError(f"planner back_off_below {self.back_off_below} is negative; give a share of the standoff "
                             "(0: never back off, inf: whenever it is the cheapest)")
        for name in ("first_speeds", "first_turns", "second_speeds", "second_turns"):
            value = getattr(self, name)
            if not isinstance(value, int) or not 1 <= value <= 41:
                raise ValueError(f"planner {name} {value!r} is outside 1..41 (a whole number)")
        if not 0 <= self.turn_first_longest <= self.first_seconds + self.second_seconds:
            raise ValueError(f"planner turn_first_longest {self.turn_first_longest} is outside 0..the horizon")
        if self.first_seconds + self.second_seconds < 3.0 - 1e-9:
            raise ValueError(f"planner horizon {self.first_seconds + self.second_seconds:g} s is under 3 s; "
                             "raise first_seconds or second_seconds")
        if self.step_seconds > self.first_seconds or self.second_step_seconds > self.second_seconds:
            raise ValueError(f"planner steps ({self.step_seconds:g}, {self.second_step_seconds:g} s) are longer than "
                             f"their commands ({self.first_seconds:g}, {self.second_seconds:g} s); shorten them")
        if not 0 <= self.view_margin_deg < 30:
            raise ValueError(f"planner view_margin_deg {self.view_margin_deg} is outside 0..30")
        if not 0 < self.view_budget <= 1:
            raise ValueError(f"planner view_budget {self.view_budget} is outside (0, 1]")
        if not 0 < self.view_band < 1:
            raise ValueError(f"planner view_band {self.view_band} is outside (0, 1)")
        if not 0 < self.band_share <= 1:
            raise ValueError(f"planner band_share {self.band_share} is outside (0, 1]")
        for item in fields(self):
            if item.name.endswith(("_weight", "_cost", "margin", "clearance")) and getattr(self, item.name) < 0:
                raise ValueError(f"planner {item.name} {getattr(self, item.name)} must not be negative")


# the detector follower's planner: a look-alike in the line of sight takes the target's place in the detector's
# frame and makes it read the target behind it too near, so standing there costs as an obstacle's hiding does;
# the truth sees through it (the expert kept 11 of 12 tuning episodes with this cost, 12 without: docs/worlds.md).
# It backs off only while the target is nearer than 0.7 of the standoff: its camera sees only ahead, so what
# stands behind it is a scan seconds old. In a drawn world the target keeps 0.75 of the standoff from it, so
# there it never does; in the empty room, where a target may drive at it, it still keeps the band (which ends
# at 0.5). On the tuning seed (48 x 60 s a world) backing off into a post it had passed or a distractor behind
# it was 2 of the 4 collisions of `distracted`; with this, success 0.85 / 0.69 / 0.69 -> 0.88 / 0.75 / 0.85 in
# `single` / `distracted` / `ambiguous`, collisions 0.04 / 0.08 / 0.06 -> 0.02 / 0.00 / 0.02, the empty
# room's 24 x 60 s all kept; on the benchmark's seed 0, measured after, no better (16 of 30 against 17, its
# collisions all driving forward: docs/worlds.md, "It does not back off blind")
DETECTOR_PLANNER = PlannerConfig(robot_hidden_weight=6.0, back_off_below=0.7)

# today's pair network on the pipeline (policies/follower.py): in the open the law drives, its feedback on
# the network's newest reading, and the planner takes over where the law's rollout meets a wall, an obstacle or
# a robot. On the tuning seed's sustained turns (40 x 60 s of `circle` and of `figure8`) the planner's own
# choice lost 3 and 1 by distance, the law first 1 and 0 (docs/worlds.md, "The law first")
NETWORK_PLANNER = PlannerConfig(law_first=1)
