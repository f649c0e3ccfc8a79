"""The tracker's ablation: each robot taken to be the sighting nearest where it was last seen, standing still.

``NearestSighting`` keeps the tracker's surface (tracks, the target, births and ends, the follower's
odometry) and drops what the tracker adds to a detector: no motion model (a track stands where its
last sighting put it, with no velocity, so the planner predicts it still and the law has no
feed-forward), no gate and no optimal assignment (each track, the target's first, takes the nearest
sighting left within ``NEAREST_REACH``), and so no coasting along a robot's path while it is hidden.
What the follower keeps with it and without it is what the tracker is worth (``detector-follower-no-tracker``).
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.perception.record import Sighting
from deeptrack_cli.tracking.track import sighting_positions
from deeptrack_cli.tracking.tracker import Tracker

NEAREST_REACH = 1.0  # m: a track takes no sighting farther than this from where it was last seen


class NearestSighting(Tracker):
    """The tracker with the nearest sighting in place of the filter and the assignment (the module's text)."""

    def _update_tracks(self, sightings: list[Sighting], confident: list[int], weak: list[int],
                       dt: float) -> list[tuple[int, int]]:
        places = sighting_positions(sightings, self.odometry, self.config)[0]
        order = sorted(range(len(self._tracks)), key=lambda k: self._tracks[k] is not self.target)
        free, pairs = set(range(len(sightings))), []
        for k in order:
            track = self._tracks[k]
            track.matched = False
            track.since_matched += max(dt, 0.0)
            if not free:
                continue
            n = min(free, key=lambda m: float(np.hypot(*(places[m] - track.state[:2]))))
            if np.hypot(*(places[n] - track.state[:2])) <= NEAREST_REACH:
                track.state = np.concatenate([places[n], np.zeros(3)])
                free.discard(n)
                pairs.append((k, n))
        for k, n in pairs:
            self._tracks[k].count_match(sightings[n], self.config)
        return pairs
