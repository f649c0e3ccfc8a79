"""The closed-loop stage: the follower drives what a policy answers, nothing is put back."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from deeptrack_cli.configs.backend import LOCAL, check_backend
from deeptrack_cli.configs.checks import require, require_choice, require_finite, require_seeds
from deeptrack_cli.configs.collect import parse_image_size
from deeptrack_cli.configs.pipeline import planner_config, tracker_config
from deeptrack_cli.configs.world import WorldSpec, fold_world
from deeptrack_cli.formats import CONTINUOUS, MODES, STOP_AND_GO, mode_of

# policies renamed: the old name is still accepted where users type it, and runs (and is stored as) the new one
RENAMED_POLICIES = {"network-follower": "follower"}

SCENARIOS = mode_of(STOP_AND_GO).track_scenarios
CONTINUOUS_SCENARIOS = mode_of(CONTINUOUS).track_scenarios
FOLLOWER_V_RANGE = (-0.2, 0.7)  # m/s, what a continuous follower may be sent (it may back off)
FOLLOWER_W_MAX = 1.0  # rad/s, either way


@dataclass(frozen=True)
class TrackConfig:
    """Everything `deeptrack track` needs."""

    # 'stop-and-go' (the paper's protocol: one robot moves at a time) or 'continuous' (both
    # move at once, the follower sees and acts at --camera-hz)
    mode: str = "stop-and-go"
    # comma-separated policies to run (default stop-and-go: oracle,still,visual-servo,model;
    # continuous: expert,pose-feedback,copy,visual-servo,still)
    policies: tuple[str, ...] | None = None
    model: str | None = None  # checkpoint for the 'model' policy
    # continuous: the robot detector the detector-follower policies run (e.g. models/detector.pt); none: --model
    detector: str | None = None
    data: str | None = None  # dataset whose scene, step and classes the loop uses (else the checkpoint's)
    # what the target does (default stop-and-go: classes; continuous: uniform). Stop-and-go:
    # classes, uniform, file ('v, w' per step); continuous: uniform, classes, circle, figure8,
    # zigzag, stop-go, file ('t, v, w' lines)
    scenario: str | None = None
    scenario_file: str | None = None  # the scripted path of --scenario file
    episodes: int = 50  # episodes per policy, the same seeded ones for every policy
    steps: int = 50  # stop-and-go: steps per episode at most
    seed: int = 0  # seed of the episodes' placements, starts and target commands
    hold_min: int = 1  # a scenario command is held for hold_min..hold_max steps
    hold_max: int = 4  # see hold_min
    distance_band: float = 0.5  # lost when the distance leaves start * (1 +- band)
    out: str = "runs/track"  # run folder (must not exist unless --resume)
    video: bool = False  # an MP4 of the follower's view for the first episode of each policy
    trajectories: int = 4  # episodes drawn in the trajectory plot
    workers: int = 0  # processes running episodes; 0: one per core
    # where the episodes run: 'local' (processes here) or 'ray' (Ray tasks; pip install -e '.[ray]')
    backend: str = LOCAL
    # --backend ray: '' starts a Ray instance here of --workers CPUs, 'auto' joins the running cluster,
    # ray://HOST:PORT a remote one
    ray_address: str = ""
    seconds: float = 60.0  # continuous: length of an episode, s
    camera_hz: int = 10  # continuous: camera and controller rate, Hz (must divide the physics rate)
    lost_seconds: float = 2.0  # continuous: lost once the target has been out of view longer than this, s
    standoff: float | None = None  # continuous: distance to keep, m (default: each episode's start distance)
    start_distance: tuple[float, float] = (1.0, 3.0)  # continuous: start distance drawn from this range, m
    start_bearing_deg: float = 15.0  # continuous: start bearing drawn from +-this, deg
    start_heading_deg: float = 30.0  # continuous: the target's start heading, relative, drawn from +-this, deg
    hold_seconds: tuple[float, float] = (1.0, 4.0)  # continuous: a random velocity is held this long, s
    v_range: tuple[float, float] | None = None  # continuous: the target's v range, m/s (default: the dataset's)
    w_range: tuple[float, float] | None = None  # continuous: the target's w range, rad/s (default: the dataset's)
    # continuous: WIDTHxHEIGHT of the follower's camera (default: the dataset's or checkpoint's; 160x120 without)
    image_size: str | None = None
    physics_hz: int | None = None  # continuous: physics rate, Hz (default: the dataset's or checkpoint's; 50 without)
    follower_v_range: tuple[float, float] = FOLLOWER_V_RANGE  # continuous: what the follower may be sent, m/s
    follower_w_max: float = FOLLOWER_W_MAX  # continuous: the follower's turn rate limit either way, rad/s
    # continuous: the world the episodes run in (--world, --obstacles, --distractors, --distractor-look)
    world: WorldSpec = dataclasses.field(default_factory=WorldSpec)
    # continuous: the planner's settings as KEY=VALUE,... over its defaults (planning/config.py), for the
    # planner-* policies
    planner: str = ""
    # continuous: the tracker's settings as KEY=VALUE,... over its defaults (tracking/config.py), for the expert
    tracker: str = ""

    upgrade_stored = staticmethod(fold_world)  # a config.json of the flat world form, before WorldSpec

    def __post_init__(self) -> None:
        if not isinstance(self.world, WorldSpec):  # a name or the stored form, as the environment's keyword takes
            object.__setattr__(self, "world", WorldSpec.of(self.world))
        require_finite(self)
        require_seeds(self)
        check_backend(self.backend, self.ray_address)
        require_choice(self.mode, MODES, "--mode")
        mode = mode_of(self.mode)
        # the mode's defaults, written into the config so a run folder shows what ran
        if self.policies is None:
            object.__setattr__(self, "policies", mode.track_policies)
        object.__setattr__(self, "policies", tuple(RENAMED_POLICIES.get(name, name) for name in self.policies))
        if self.scenario is None:
            object.__setattr__(self, "scenario", mode.track_scenarios[0])
        require(len(self.policies) >= 1, "--policy needs at least one policy")
        require(self.episodes >= 1, f"--episodes must be at least 1, got {self.episodes}")
        require(0 < self.distance_band < 1, f"--distance-band {self.distance_band} is outside (0, 1)")
        require(self.workers >= 0, f"--workers must be 0 (all cores) or more, got {self.workers}")
        require(mode.drawn_worlds or self.world == WorldSpec(),
                f"--world {self.world.world} and the object options run in --mode continuous only")
        require_choice(self.scenario, mode.track_scenarios, "--scenario", f" in {self.mode} mode")
        require(self.scenario != "file" or bool(self.scenario_file),
                f"--scenario file needs --scenario-file with one '{mode.scenario_line}' a line")
        self._check_values()

    def _check_values(self) -> None:
        """The options' ranges, checked in either mode (an option the mode does not read is still a bad value)."""
        require(self.steps >= 1, f"--steps must be at least 1, got {self.steps}")
        require(1 <= self.hold_min <= self.hold_max, "hold steps must satisfy 1 <= hold_min <= hold_max")
        require(1.0 <= self.seconds <= 3600.0, f"--seconds {self.seconds} is outside 1..3600")
        require(1 <= self.camera_hz <= 60, f"--camera-hz {self.camera_hz} is outside 1..60")
        require(0 < self.lost_seconds <= self.seconds, f"--lost-seconds {self.lost_seconds} is outside (0, --seconds]")
        require(self.standoff is None or 0.5 <= self.standoff <= 5.0, f"--standoff {self.standoff} m is outside 0.5..5")
        require(0.5 <= self.start_distance[0] <= self.start_distance[1] <= 5.0,
                f"--start-distance {self.start_distance} must satisfy 0.5 <= low <= high <= 5")
        require(0 <= self.start_bearing_deg <= 25,
                f"--start-bearing-deg {self.start_bearing_deg} is outside 0..25 (the target must start in view)")
        require(0 <= self.start_heading_deg <= 180, f"--start-heading-deg {self.start_heading_deg} is outside 0..180")
        require(0 < self.hold_seconds[0] <= self.hold_seconds[1], "--hold-seconds must satisfy 0 < low <= high")
        require(self.v_range is None or 0 <= self.v_range[0] < self.v_range[1],
                f"--v-range {self.v_range} must satisfy 0 <= low < high")
        require(self.w_range is None or self.w_range[0] < self.w_range[1],
                f"--w-range {self.w_range} must be low < high")
        require(self.physics_hz is None or 20 <= self.physics_hz <= 1000,
                f"--physics-hz {self.physics_hz} is outside 20..1000")
        require(self.follower_v_range[0] <= 0 < self.follower_v_range[1],
                f"--follower-v-range {self.follower_v_range} must satisfy low <= 0 < high")
        require(self.follower_w_max > 0, f"--follower-w-max must be positive, got {self.follower_w_max}")
        planner_config(self.planner)
        tracker_config(self.tracker)
        if self.image_size is not None:
            parse_image_size(self.image_size)

    def to_dict(self) -> dict[str, Any]:
        """The config as a run folder stores it, its world in the world's stored form (``WorldSpec.stored``)."""
        return {**dataclasses.asdict(self), "world": self.world.stored()}
