"""Never moves: the floor every policy must beat."""

from __future__ import annotations

import numpy as np

from deeptrack_cli.track.continuous.policies.base import ServoAction, ServoObservation, ServoPolicy, register


@register("still")
class StillPolicy(ServoPolicy):
    def act(self, observation: ServoObservation) -> ServoAction:
        return ServoAction(np.zeros(2))
