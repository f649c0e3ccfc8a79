"""The paper's network from a checkpoint: the class it reads becomes the follower's velocity; both modes.

A class head's answer is its class's velocity; a velocity head's is its [v, w] as it is (the
class reported beside it is the nearest one). In stop-and-go it reads the protocol's pair. At
camera rate it compares the newest frame with the one a dataset step back (4 s at 10 Hz: 40
frames), as the network was trained, and the answer is sent within the follower's limits: the
paper's law run continuously. The follower moves between those frames, which the network never
saw in training; the learned follower (follower.py) is built for that.
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.checkpoint import check_classes, checkpoint_classes, load_checkpoint, models_from_checkpoint
from deeptrack_cli.model.ensemble import EnsemblePredictor
from deeptrack_cli.model.inference import PairPredictor, answer_classes, answer_velocities
from deeptrack_cli.policies.base import CONTINUOUS, STOP_AND_GO, Action, Policy, PolicyContext, register
from deeptrack_cli.policies.history import Frame, FrameBuffer


@register("model")
class ModelPolicy(Policy):
    """On the pair of the paper's protocol (stop-and-go mode)."""

    modes = frozenset({STOP_AND_GO})
    is_classifier = True

    def __init__(self, context: PolicyContext):
        super().__init__(context)
        models = models_from_checkpoint(self.checked(context))
        self.predictor = PairPredictor(models[0]) if len(models) == 1 else EnsemblePredictor(models)

    @staticmethod
    def checked(context: PolicyContext) -> dict:
        """The checkpoint, refused when it is missing, unsafe, a follower's, or for other classes."""
        if not context.model_path:
            raise UserInputError("policy 'model' needs --model with a checkpoint made by `deeptrack train`")
        checkpoint = load_checkpoint(context.model_path)
        if checkpoint.get("kind") == "follower":
            raise UserInputError(f"{context.model_path} is a follower checkpoint; run it with --policy follower "
                                 "in --mode continuous")
        check_classes(checkpoint_classes(checkpoint), context.classes, context.model_path, "the loop's scene")
        return checkpoint

    @classmethod
    def check_setup(cls, context: PolicyContext) -> None:
        cls.checked(context)

    @property
    def network_seconds(self) -> float:
        return self.predictor.seconds

    def frame_pair(self, observation) -> tuple[np.ndarray, np.ndarray]:
        """The two frames the network compares: the protocol's I1 and I2."""
        image1, image2 = observation["image"]
        return image1, image2

    def act(self, observation, info) -> Action:
        outputs = self.predictor(*self.frame_pair(observation))
        k = int(answer_classes(outputs, self.context.classes)[0])
        velocity = np.asarray(answer_velocities(outputs, self.context.classes)[0], dtype=np.float64)
        return Action(self.limited(*velocity), k, note=f"class {k}")


@register("model")
class StreamModelPolicy(ModelPolicy):
    """At camera rate (continuous mode): the frame a dataset step back beside the newest."""

    modes = frozenset({CONTINUOUS})

    def __init__(self, context: PolicyContext):
        super().__init__(context)
        self.frames_back = max(1, round(context.step_seconds * context.camera_hz))
        self.history = FrameBuffer(self.frames_back + 1)

    def reset(self) -> None:
        self.history.clear()

    def frame_pair(self, observation) -> tuple[np.ndarray, np.ndarray]:
        self.history.push(Frame(float(observation["time"][0]), observation["image"]))
        return self.history.oldest_within(self.frames_back).image, observation["image"]
