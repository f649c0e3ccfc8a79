"""Never moves: the floor every policy must beat."""

from __future__ import annotations

import numpy as np

from deeptrack_cli.track.policies.base import Action, Observation, Policy, register


@register("still")
class StillPolicy(Policy):
    def act(self, observation: Observation) -> Action:
        return Action(np.zeros(2))
