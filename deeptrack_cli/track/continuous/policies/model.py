"""The paper's network at camera rate: the class it reads is copied as the follower's velocity.

It compares the newest frame with the one a dataset step back (4 s at 10 Hz: 40 frames), as
the network was trained, and sends the class velocity: the paper's law run continuously.
The follower moves between those frames, which the network never saw in training; the
learned follower is built for that.
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.checkpoint import check_classes, checkpoint_classes, load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.inference import PairPredictor, answer_classes, answer_velocities
from deeptrack_cli.track.continuous.policies.base import (
    ServoAction,
    ServoContext,
    ServoObservation,
    ServoPolicy,
    register,
)


@register("model")
class ContinuousModelPolicy(ServoPolicy):
    def __init__(self, context: ServoContext):
        super().__init__(context)
        checkpoint = self.checked(context.model_path, context.classes)
        self.predictor = PairPredictor(model_from_checkpoint(checkpoint))
        self.frames_back = max(1, round(context.step_seconds * context.camera_hz))

    @staticmethod
    def checked(model_path: str | None, classes: np.ndarray) -> dict:
        if not model_path:
            raise UserInputError("policy 'model' needs --model with a checkpoint made by `deeptrack train`")
        checkpoint = load_checkpoint(model_path)
        check_classes(checkpoint_classes(checkpoint), classes, model_path, "the loop's scene")
        if checkpoint.get("kind") == "follower":
            raise UserInputError(f"{model_path} is a follower checkpoint; run it with --policy follower")
        return checkpoint

    @classmethod
    def check_setup(cls, model_path: str | None, classes: np.ndarray) -> None:
        cls.checked(model_path, classes)

    @property
    def network_seconds(self) -> float:
        return self.predictor.seconds

    def act(self, observation: ServoObservation) -> ServoAction:
        frames = observation.frames
        outputs = self.predictor(frames.oldest_within(self.frames_back).image, frames.back(0).image)
        k = int(answer_classes(outputs, self.context.classes)[0])
        velocity = np.asarray(answer_velocities(outputs, self.context.classes)[0], dtype=np.float64)
        return ServoAction(self.context.limits.clip(*velocity), note=f"class {k}")
