"""Every robot in view tracked at once, and the target among them (tracker.py); perception records in.

Below ``envs/`` and ``policies/``, above ``control/`` and ``perception/``: it reads ``perception/``
records; ``control/`` never imports it.
"""

from deeptrack_cli.tracking.assignment import assign, box_overlap, gate_costs
from deeptrack_cli.tracking.config import TargetChoice, TrackerConfig
from deeptrack_cli.tracking.track import Odometry, Track
from deeptrack_cli.tracking.tracker import Tracker

__all__ = ["Odometry", "TargetChoice", "Track", "Tracker", "TrackerConfig", "assign", "box_overlap", "gate_costs"]
