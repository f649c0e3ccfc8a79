"""The Deep-Track network from a checkpoint: its class becomes the follower's velocity."""

from __future__ import annotations

import time

import numpy as np
import torch

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.track.policies.base import Action, EpisodeContext, Observation, Policy, register
from deeptrack_cli.train.checkpoint import check_classes, load_checkpoint, model_from_checkpoint
from deeptrack_cli.train.device import pick_runtime, to_input
from deeptrack_cli.train.pairs import resize_square


@register("model")
class ModelPolicy(Policy):
    is_classifier = True

    def __init__(self, context: EpisodeContext):
        super().__init__(context)
        if not context.model_path:
            raise UserInputError("policy 'model' needs --model with a checkpoint made by `deeptrack train`")
        checkpoint = load_checkpoint(context.model_path)
        classes = np.asarray(checkpoint["classes"], dtype=np.float64)
        check_classes(classes, context.classes, context.model_path, "the loop's scene")
        self.runtime = pick_runtime()
        self.network = model_from_checkpoint(checkpoint).to(self.runtime.device, memory_format=torch.channels_last)
        self.size = self.network.config.input_size

    @torch.no_grad()
    def act(self, observation: Observation) -> Action:
        started = time.perf_counter()
        image1 = resize_square(observation.image1, self.size)[None]
        image2 = resize_square(observation.image2, self.size)[None]
        with self.runtime.autocast():
            logits = self.network(to_input(image1, self.runtime), to_input(image2, self.runtime))
        k = int(logits.float().argmax(1)[0])
        self.network_seconds += time.perf_counter() - started
        return Action(np.asarray(self.context.classes[k], dtype=np.float64), k)
