"""The class nearest to the target's true command: a perfect classifier, the method's ceiling."""

from __future__ import annotations

from deeptrack_cli.track.policies.base import Action, Observation, Policy, register


@register("oracle")
class OraclePolicy(Policy):
    is_classifier = True

    def act(self, observation: Observation) -> Action:
        return self.class_action(observation.true_command)
