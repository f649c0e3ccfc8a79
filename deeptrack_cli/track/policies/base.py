"""What a policy sees and answers. A new policy is a new file in this folder with @register."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.track.registry import Registry


@dataclass(frozen=True)
class EpisodeContext:
    """Fixed for an episode: the class table, the step, the camera, the start placement."""

    classes: np.ndarray  # (K, 2) [v, w]
    step_seconds: float
    camera: CameraConfig
    start_distance: float  # m, target from follower at the start
    v_range: tuple[float, float]
    w_range: tuple[float, float]
    model_path: str | None = None


@dataclass(frozen=True)
class Observation:
    image1: np.ndarray  # the follower's frame before the target moved (H, W, 3) uint8
    image2: np.ndarray  # ... and after
    true_command: np.ndarray  # (2,) the target's command: only the oracle may read it


@dataclass(frozen=True)
class Action:
    velocity: np.ndarray  # (2,) [v, w] for the follower
    predicted_class: int | None = None  # for classifier policies: the class answered


class Policy:
    """Base class: ``reset`` at each episode start, ``act`` once per step."""

    name = "policy"
    is_classifier = False  # its answers are classes, so a per-step accuracy exists
    network_seconds = 0.0  # time spent in a network, summed over calls

    def __init__(self, context: EpisodeContext):
        self.context = context

    def reset(self) -> None:
        """Forget the previous episode."""

    def act(self, observation: Observation) -> Action:
        raise NotImplementedError

    def class_action(self, velocity: np.ndarray) -> Action:
        """The nearest class of ``velocity``, as the follower would be sent it."""
        k = int(nearest_class(self.context.classes, velocity)[0])
        return Action(np.asarray(self.context.classes[k], dtype=np.float64), k)


REGISTRY = Registry("policy")
register = REGISTRY.register
