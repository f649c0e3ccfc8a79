"""Which of a frame's readings is the target the follower has been following: a gate on the filter's prediction.

A follower among look-alike robots reads "a robot" from every frame: the network's single
reading may be of a distractor crossing the line of sight, and a detector finds every robot
alike. Each reading is compared with where the Kalman filter expects the target, in
(distance, bearing): the innovation nu = (d - d_pred, b - b_pred) and its covariance
S = P + R, P the filter's predicted position spread carried into (distance, bearing), R the
spread of the reading itself (``GateNoise``). The squared Mahalanobis distance nu' S^-1 nu is
chi-square with 2 degrees of freedom for a reading of the target; a reading beyond ``gate``
(the 0.999 quantile by default) is taken for another robot.

The choice (``associate``):

1. the network's reading, when the network sees a robot and its reading is inside the gate
   (it carries the target's velocity and turn rate as well);
2. else the detector's candidate inside the gate nearest the prediction (a reading of position
   only, read geometrically from the image);
3. else none: the follower coasts on the prediction.

With only the target in view and the network reading it within its usual error, step 1
always holds, and the follower does what it did without association.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

NETWORK, DETECTOR = "network", "detector"
CHI2_2DOF_999 = 13.816  # the 0.999 quantile of chi-square with 2 degrees of freedom


@dataclass(frozen=True)
class Prediction:
    """Where the filter expects the target in the follower's frame, and how sure it is."""

    distance: float  # m
    bearing: float  # rad, positive left
    covariance: np.ndarray  # (2, 2) over (distance m, bearing rad)


@dataclass(frozen=True)
class Candidate:
    """One reading of a robot in the frame: the network's, or one of the detector's."""

    distance: float  # m
    bearing: float  # rad, positive left
    source: str  # NETWORK or DETECTOR
    box: tuple[int, int, int, int] | None = None  # (x, y, width, height) px in the frame, the detector's


@dataclass(frozen=True)
class GateNoise:
    """The spread of one reading about the truth, and the gate (docs/worlds.md: the shipped network's
    readings of the target on tuning seeds score a median of 0.3-0.4 against it, 1-2.5 % beyond the gate)."""

    range_m: float = 0.15  # m, of a distance reading, plus ...
    range_fraction: float = 0.05  # ... this fraction of the distance
    bearing_deg: float = 3.0  # of a bearing reading
    gate: float = CHI2_2DOF_999  # squared Mahalanobis distance beyond which a reading is another robot's

    def covariance(self, distance: float) -> np.ndarray:
        sd_range = self.range_m + self.range_fraction * max(distance, 0.0)
        return np.diag([sd_range ** 2, math.radians(self.bearing_deg) ** 2])


@dataclass(frozen=True)
class Association:
    """What one frame's association chose, and from what (for the follower's law and the videos)."""

    chosen: Candidate | None  # None: coast on the prediction
    candidates: tuple[Candidate, ...]  # the network's reading (when it saw a robot) and the detector's
    scores: tuple[float, ...]  # each candidate's squared Mahalanobis distance from the prediction
    prediction: Prediction

    @property
    def box(self) -> tuple[int, int, int, int] | None:
        """The image box of the chosen robot: the detector's candidate chosen, or the one the
        network's chosen reading lies nearest (inside the gate), or None."""
        if self.chosen is None:
            return None
        if self.chosen.box is not None:
            return self.chosen.box
        boxed = [c for c in self.candidates if c.box is not None]
        if not boxed:
            return None
        return min(boxed, key=lambda c: abs(c.bearing - self.chosen.bearing)).box


def innovation_distance(prediction: Prediction, candidate: Candidate, noise: GateNoise) -> float:
    """nu' S^-1 nu for ``candidate`` against ``prediction`` (the module's text)."""
    bearing = math.remainder(candidate.bearing - prediction.bearing, math.tau)
    nu = np.array([candidate.distance - prediction.distance, bearing])
    spread = prediction.covariance + noise.covariance(candidate.distance)
    return float(nu @ np.linalg.solve(spread, nu))


def associate(prediction: Prediction, network: Candidate | None, detections: Sequence[Candidate],
              noise: GateNoise = GateNoise()) -> Association:
    """The reading that is the target's (the network's first, then the nearest detection), or none."""
    candidates = ((network,) if network is not None else ()) + tuple(detections)
    scores = tuple(innovation_distance(prediction, c, noise) for c in candidates)
    inside = [(score, c) for score, c in zip(scores, candidates, strict=True) if score <= noise.gate]
    chosen = next((c for _, c in inside if c.source == NETWORK), None)
    if chosen is None and inside:
        chosen = min(inside, key=lambda pair: pair[0])[1]
    return Association(chosen, candidates, scores, prediction)
