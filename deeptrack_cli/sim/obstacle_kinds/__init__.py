"""The obstacle kinds a drawn world's obstacles are drawn from, one module each, registered here by name.

A new kind is one module beside these (what it answers: ``base.ObstacleKind``), imported and
registered below; the layout, the free-floor scan, the room's checks and the scene take it from
there.
"""

from deeptrack_cli.sim.obstacle_kinds.base import register
from deeptrack_cli.sim.obstacle_kinds.box import BOX
from deeptrack_cli.sim.obstacle_kinds.pillar import PILLAR
from deeptrack_cli.sim.obstacle_kinds.table import TABLE

register(BOX)
register(PILLAR)
register(TABLE)
