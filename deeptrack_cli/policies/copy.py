"""The target's own velocity, sent to the follower: ``copy`` as it is, ``oracle`` snapped to a class.

``copy`` is the paper's law with a perfect reading: in stop-and-go it is the collection's step
4 (the follower drives what the target drove), at camera rate it shows that copying alone
drifts. ``oracle`` is the class nearest to the target's true command, a perfect classifier:
the method's ceiling. Both read the truth, so both are privileged.
"""

from __future__ import annotations

from deeptrack_cli.policies.base import Action, Policy, register


@register("copy")
class CopyPolicy(Policy):
    privileged = True

    def act(self, observation, info) -> Action:
        v_t, w_t = info["target_velocity"]
        return Action(self.limited(float(v_t), float(w_t)))


@register("oracle")
class OraclePolicy(Policy):
    privileged = True
    is_classifier = True

    def act(self, observation, info) -> Action:
        action = self.class_action(info["target_velocity"])
        k = action.predicted_class
        return Action(self.limited(*action.velocity), k, note=f"class {k}")
