"""What `deeptrack collect --mode continuous` records: episodes of the continuous world.

The follower is driven by the expert with perturbations (noise on its commands, short random
excursions, a delay), so the frames cover the relative poses a learned follower visits, not
only the expert's perfect standoff (docs/protocol.md §13).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from deeptrack_cli.configs.checks import require, require_finite

EPISODE_SCENARIOS = ("uniform", "classes", "circle", "figure8", "zigzag", "stop-go")


@dataclass(frozen=True)
class EpisodeSettings:
    """The continuous collection; the velocity ranges, seed, output and workers are the collect config's."""

    episodes: int = 120  # continuous: episodes recorded
    seconds: float = 30.0  # continuous: length of an episode at most, s
    camera_hz: int = 10  # continuous: frames per second (must divide the physics rate)
    physics_hz: int = 50  # continuous: physics rate, Hz (replaces the scene's)
    # continuous: target motions, taken in turn episode by episode
    scenarios: tuple[str, ...] = EPISODE_SCENARIOS
    start_distance: tuple[float, float] = (0.8, 3.5)  # continuous: start distance (and standoff), m
    start_bearing_deg: float = 25.0  # continuous: start bearing drawn from +-this, deg
    start_heading_deg: float = 45.0  # continuous: the target's relative start heading, +-this, deg
    hold_seconds: tuple[float, float] = (1.0, 4.0)  # continuous: a random target velocity is held this long, s
    noise_v: float = 0.05  # continuous: standard deviation of the noise on the follower's v, m/s
    noise_w: float = 0.15  # continuous: standard deviation of the noise on the follower's w, rad/s
    excursion_rate: float = 0.15  # continuous: random excursions started per second
    excursion_seconds: tuple[float, float] = (0.5, 1.5)  # continuous: how long an excursion drives, s
    max_delay_ticks: int = 3  # continuous: the expert acts on the truth of 0..this many frames ago (per episode)
    # continuous: a follower checkpoint that drives instead of the perturbed expert (DAgger rounds)
    driver_model: str | None = None
    expert_share: float = 0.0  # continuous: with --driver-model, the share of episodes the perturbed expert drives
    distance_band: float = 0.75  # continuous: an episode ends when |d - d*| > band * d*
    lost_seconds: float = 2.0  # continuous: ... or when the target has been out of view this long

    def __post_init__(self) -> None:
        require_finite(self)
        require(self.episodes >= 1, f"--episodes must be at least 1, got {self.episodes}")
        require(1.0 <= self.seconds <= 600.0, f"--seconds {self.seconds} is outside 1..600")
        require(1 <= self.camera_hz <= 60, f"--camera-hz {self.camera_hz} is outside 1..60")
        require(20 <= self.physics_hz <= 1000, f"--physics-hz {self.physics_hz} is outside 20..1000")
        require(self.physics_hz % self.camera_hz == 0,
                f"--camera-hz {self.camera_hz} does not divide --physics-hz {self.physics_hz}")
        require(len(self.scenarios) >= 1, "--scenarios needs at least one scenario")
        require(0.5 <= self.start_distance[0] <= self.start_distance[1] <= 5.0,
                f"--start-distance {self.start_distance} must satisfy 0.5 <= low <= high <= 5")
        require(0 <= self.start_bearing_deg <= 30, f"--start-bearing-deg {self.start_bearing_deg} is outside 0..30")
        require(0 <= self.start_heading_deg <= 180, f"--start-heading-deg {self.start_heading_deg} is outside 0..180")
        require(0 < self.hold_seconds[0] <= self.hold_seconds[1], "--hold-seconds must satisfy 0 < low <= high")
        require(self.noise_v >= 0 and self.noise_w >= 0, "--noise-v and --noise-w must not be negative")
        require(self.excursion_rate >= 0, "--excursion-rate must not be negative")
        require(0 < self.excursion_seconds[0] <= self.excursion_seconds[1],
                "--excursion-seconds must satisfy 0 < low <= high")
        require(0 <= self.max_delay_ticks <= 20, f"--max-delay-ticks {self.max_delay_ticks} is outside 0..20")
        require(0 < self.distance_band < 1, f"--distance-band {self.distance_band} is outside (0, 1)")
        require(self.lost_seconds > 0, "--lost-seconds must be positive")
        require(0.0 <= self.expert_share <= 1.0, f"--expert-share {self.expert_share} is outside 0..1")
        for name in self.scenarios:
            require(name in EPISODE_SCENARIOS,
                    f"--scenarios: {name!r} is unknown; use some of {', '.join(EPISODE_SCENARIOS)}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)
