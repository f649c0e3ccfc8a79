"""The data collection stage: the paper's 4-step protocol at every position."""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from typing import Any

from deeptrack_cli.configs.backend import BACKEND_FIELDS, LOCAL, check_backend
from deeptrack_cli.configs.checks import require, require_choice, require_finite, require_seeds
from deeptrack_cli.configs.episodes import EpisodeSettings
from deeptrack_cli.configs.loader import config_from_dict
from deeptrack_cli.configs.sim import CameraConfig, SimConfig
from deeptrack_cli.configs.world import WorldSpec, store_world
from deeptrack_cli.domain.classes import PAPER_CLASSES, validate_table
from deeptrack_cli.domain.placements import choose_placements, placement_grid
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.formats import CONTINUOUS, MODES, STOP_AND_GO, mode_name, mode_of

SAMPLING_MODES = ("uniform", "classes")
COMPRESSIONS = ("gzip", "lzf", "none")

# Fields that say where or how fast a collection runs, not what it contains: two runs that
# differ only in these make the same file, so resuming across them is allowed.
RUN_ONLY_FIELDS = ("out", "workers", "overwrite", *BACKEND_FIELDS)


@dataclass(frozen=True)
class CollectConfig:
    """Everything `deeptrack collect` needs; the defaults make the paper's dataset."""

    positions: int = 20  # relative placements of the target, the paper's 20
    pairs: int = 8000  # image pairs in all, split evenly over the positions
    out: str = "data/deeptrack.h5"  # the HDF5 file written
    seed: int = 0  # one seed for every random draw of the collection
    workers: int = 0  # worker processes; 0 means one per CPU core
    # where the jobs run: 'local' (processes here) or 'ray' (Ray tasks; pip install -e '.[ray]')
    backend: str = LOCAL
    # --backend ray: '' starts a Ray instance here of --workers CPUs, 'auto' joins the running cluster,
    # ray://HOST:PORT a remote one
    ray_address: str = ""
    step_seconds: float = 4.0  # how long each velocity is sent (the paper: 5 s; see README)
    sampling: str = "uniform"  # 'uniform': velocities from the ranges; 'classes': exact classes
    classes: tuple[tuple[float, float], ...] = PAPER_CLASSES  # [v, w] rows, m/s and rad/s
    classes_file: str | None = None  # where the class table came from, if not the default
    v_range: tuple[float, float] = (0.0, 0.5)  # m/s, linear velocity range (low excluded)
    w_range: tuple[float, float] = (-0.3, 0.3)  # rad/s, angular velocity range
    forward_m: tuple[float, ...] = (1.0, 1.5, 2.0, 2.5, 3.0)  # placement grid, ahead
    lateral_m: tuple[float, ...] = (-0.3, -0.1, 0.1, 0.3)  # placement grid, to the left
    compression: str = "gzip"  # HDF5 filter for the images (see benchmarks/compression.py)
    compression_level: int = 1  # gzip level
    overwrite: bool = False  # replace an existing file made with another config
    # 'stop-and-go': pairs of the paper's protocol at every position ('pairs' reads the same); 'continuous':
    # episodes of the continuous world, the follower driven by the perturbed expert (160x120 unless --image-size)
    mode: str = STOP_AND_GO
    continuous: EpisodeSettings = field(default_factory=EpisodeSettings)
    # the world the pairs or episodes are recorded in (--world, --obstacles, --distractors, --distractor-look)
    world: WorldSpec = field(default_factory=WorldSpec)
    sim: SimConfig = field(default_factory=SimConfig)

    def __post_init__(self) -> None:
        require_finite(self)
        require_seeds(self)
        object.__setattr__(self, "mode", mode_name(self.mode))
        require_choice(self.mode, MODES, "--mode")
        require(self.pairs >= 1, f"--pairs must be at least 1, got {self.pairs}")
        require(self.positions >= 1, f"--positions must be at least 1, got {self.positions}")
        fitting = self.pairs - self.pairs % self.positions or self.positions
        require(self.pairs % self.positions == 0, f"--pairs {self.pairs} is not divisible by --positions "
                f"{self.positions}; use a multiple of {self.positions}, e.g. {fitting}")
        self.placements()  # raises when there are more positions than placements
        require(self.workers >= 0, f"--workers must be 0 (all cores) or more, got {self.workers}")
        check_backend(self.backend, self.ray_address)
        require(0.1 <= self.step_seconds <= 10.0, f"--step-seconds {self.step_seconds} is outside 0.1..10")
        require_choice(self.sampling, SAMPLING_MODES, "--sampling")
        require_choice(self.compression, COMPRESSIONS, "compression")
        require(0 <= self.compression_level <= 9, f"compression level {self.compression_level} is outside 0..9")
        require(self.v_range[1] <= self.sim.robot.max_linear_speed, f"v range {self.v_range} exceeds the robot's "
                "top speed")
        validate_table(self.classes, self.v_range, self.w_range, source=self.classes_file or "class table")

    @property
    def pairs_per_position(self) -> int:
        return self.pairs // self.positions

    @property
    def longest_step_m(self) -> float:
        """The farthest a robot drives in one step at the top of the velocity range."""
        return self.v_range[1] * self.step_seconds

    @property
    def records_episodes(self) -> bool:
        """Continuous mode: episodes are recorded, with their own settings and physics rate (the collection
        itself asks its mode in ``data.collect.recording``)."""
        return mode_of(self.mode).records_episodes

    @property
    def world_sim(self) -> SimConfig:
        """The scene as it runs: a continuous collection runs its physics at ``continuous.physics_hz``."""
        if self.records_episodes:
            return dataclasses.replace(self.sim, physics_hz=self.continuous.physics_hz)
        return self.sim

    @property
    def resolved_workers(self) -> int:
        return self.workers or os.cpu_count() or 1

    def placements(self) -> list[tuple[float, float]]:
        return choose_placements(placement_grid(self.forward_m, self.lateral_m), self.positions)

    def to_dict(self) -> dict[str, Any]:
        """The config as stored; a stop-and-go collection leaves the continuous fields out, and a collection in
        the empty world its world, so their files and fingerprints are those of the collections made
        before continuous mode and the drawn worlds."""
        data = dataclasses.asdict(self)
        if not self.records_episodes:
            del data["mode"], data["continuous"]
        return store_world(data, self.world)

    def content_dict(self) -> dict[str, Any]:
        """The fields that decide what the file holds (compared when resuming)."""
        return json.loads(json.dumps(content_fields(self.to_dict())))


def content_fields(config: dict[str, Any]) -> dict[str, Any]:
    """A collect config (a dict, as stored in a file) without its run-only fields."""
    return {key: value for key, value in config.items() if key not in RUN_ONLY_FIELDS}


def with_image_size(config: SimConfig, width: int, height: int) -> SimConfig:
    return dataclasses.replace(config, camera=dataclasses.replace(config.camera, width=width, height=height))


# The camera of the continuous world unless an image size is given: chosen by measurement
# (docs/protocol.md §12): 160x120 renders in 5 ms, the learned follower reads it.
CONTINUOUS_IMAGE_SIZE = (160, 120)


def continuous_collect_config(**settings: Any) -> CollectConfig:
    """A continuous collection (``EpisodeSettings`` fields as keywords) with the continuous camera."""
    base = CollectConfig(mode=CONTINUOUS, continuous=EpisodeSettings(**settings))
    return dataclasses.replace(base, sim=with_image_size(base.sim, *CONTINUOUS_IMAGE_SIZE))


def parse_image_size(text: str) -> tuple[int, int]:
    """'640x480' -> (640, 480)."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserInputError(f"--image-size {text!r} is not WIDTHxHEIGHT, e.g. 640x480") from None
    CameraConfig(width=width, height=height)  # range check
    return width, height


def collect_config_from_dict(data: dict, source: str = "collect config") -> CollectConfig:
    """Rebuild a CollectConfig from its JSON form (a dataset's or a checkpoint's copy)."""
    return config_from_dict(CollectConfig, data, source)


def same_content(stored: dict | None, config: CollectConfig) -> bool:
    """True when a stored collect config describes the same data as ``config``.

    The stored one is rebuilt first, so a field added since it was written compares at its default.
    """
    if stored is None:
        return False
    try:
        return collect_config_from_dict(stored).content_dict() == config.content_dict()
    except UserInputError:
        return False
