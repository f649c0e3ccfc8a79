"""The Deep-Track network from a checkpoint: its answer becomes the follower's velocity.

A class head's answer is its class's velocity; a velocity head's is its [v, w] as it is (the
class reported beside it is the nearest one).
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.checkpoint import check_classes, checkpoint_classes, load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.inference import PairPredictor, answer_classes, answer_velocities
from deeptrack_cli.track.policies.base import Action, EpisodeContext, Observation, Policy, register


@register("model")
class ModelPolicy(Policy):
    is_classifier = True

    def __init__(self, context: EpisodeContext):
        super().__init__(context)
        if not context.model_path:
            raise UserInputError("policy 'model' needs --model with a checkpoint made by `deeptrack train`")
        checkpoint = load_checkpoint(context.model_path)
        check_classes(checkpoint_classes(checkpoint), context.classes, context.model_path, "the loop's scene")
        self.predictor = PairPredictor(model_from_checkpoint(checkpoint))

    @property
    def network_seconds(self) -> float:
        return self.predictor.seconds

    def act(self, observation: Observation) -> Action:
        outputs = self.predictor(observation.image1, observation.image2)
        k = int(answer_classes(outputs, self.context.classes)[0])
        return Action(np.asarray(answer_velocities(outputs, self.context.classes)[0], dtype=np.float64), k)
