"""Never moves: the floor every policy must beat."""

from __future__ import annotations

import numpy as np

from deeptrack_cli.policies.base import Action, Policy, register


@register("still")
class StillPolicy(Policy):
    def act(self, observation, info) -> Action:
        return Action(np.zeros(2))
