"""The indoor room: a textured floor and four textured walls (obstacles: obstacles.py)."""

from __future__ import annotations

import shutil

import numpy as np

from deeptrack_cli.configs.sim import ArenaConfig
from deeptrack_cli.sim import textures
from deeptrack_cli.sim.bullet import p
from deeptrack_cli.streams import stream

MAX_FLOOR_CELLS = 20  # per side of a drawn room's floor


def build_arena(client: int, config: ArenaConfig, solid_walls: bool = False) -> list[int]:
    """Create the room in ``client``; returns the body ids (floor first).

    ``solid_walls``: the walls get collision shapes (worlds without relocation, where a robot
    can drive into one); otherwise they are visual only.
    """
    rng = stream(config.texture_seed)
    folder = textures.texture_folder()
    try:
        floor_png = textures.write_png(textures.floor_texture(rng), folder, "floor.png")
        bodies = [_floor(client, config, floor_png, tiled=solid_walls)]
        half = config.size / 2
        seg = config.size / config.wall_segments
        thickness = 0.1
        for side in range(4):
            for k in range(config.wall_segments):
                along = -half + seg * (k + 0.5)
                if side == 0:
                    center, extents = (half + thickness / 2, along), (thickness / 2, seg / 2)
                elif side == 1:
                    center, extents = (-half - thickness / 2, along), (thickness / 2, seg / 2)
                elif side == 2:
                    center, extents = (along, half + thickness / 2), (seg / 2, thickness / 2)
                else:
                    center, extents = (along, -half - thickness / 2), (seg / 2, thickness / 2)
                png = textures.write_png(textures.wall_texture(rng), folder, f"wall_{side}_{k}.png")
                bodies.append(_wall(client, center, extents, config.wall_height, png, solid_walls))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return bodies


def _floor(client: int, config: ArenaConfig, texture_png: str, tile_m: float = 2.0, tiled: bool = False) -> int:
    """A flat mesh whose texture repeats every ``tile_m`` metres (the renderer wraps UVs).

    ``tiled`` (a drawn world, whose solid walls hide what lies beyond them): the floor stops at the
    walls and is cut into 1 m cells. The CPU renderer scans every pixel of a triangle's bounding box,
    so two triangles reaching past the walls cost it about 0.7 ms a 160x120 frame more than small
    cells covering only the room; the texture falls on the same places either way. The empty world
    keeps its two triangles, so its frames stay as they were.
    """
    half = config.size / 2 + 1.0
    reps = 2 * half / tile_m
    if tiled:
        cells = min(int(round(config.size)), MAX_FLOOR_CELLS)  # 1 m cells, coarser in a room over 20 m
        vertices, indices, uvs = _floor_cells(config.size / 2, cells, half, tile_m)
    else:
        vertices = [[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]]
        indices, uvs = [0, 1, 2, 0, 2, 3], [[0, 0], [reps, 0], [reps, reps], [0, reps]]
    visual = p.createVisualShape(
        p.GEOM_MESH, vertices=vertices, indices=indices, uvs=uvs, normals=[[0, 0, 1]] * len(vertices),
        physicsClientId=client,
    )
    collision = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    body = p.createMultiBody(0, collision, visual, [0, 0, 0], physicsClientId=client)
    p.changeVisualShape(body, -1, textureUniqueId=p.loadTexture(texture_png, physicsClientId=client),
                        rgbaColor=[1, 1, 1, 1], physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=1.0, physicsClientId=client)
    return body


def _floor_cells(half: float, cells: int, uv_origin: float, tile_m: float) -> tuple[list, list, list]:
    """Vertices, triangle indices and UVs of a square of side 2 * ``half`` cut into ``cells`` x ``cells``
    squares; the UVs those points have on the untiled floor (its corner ``uv_origin`` m out is UV 0)."""
    side = np.linspace(-half, half, cells + 1)
    vertices = [[float(x), float(y), 0.0] for y in side for x in side]
    uvs = [[(x + uv_origin) / tile_m, (y + uv_origin) / tile_m] for x, y, _ in vertices]
    indices = []
    for row in range(cells):
        for col in range(cells):
            a = row * (cells + 1) + col
            indices += [a, a + 1, a + cells + 2, a, a + cells + 2, a + cells + 1]
    return vertices, indices, uvs


def _wall(client: int, center: tuple, extents: tuple, height: float, texture_png: str, solid: bool) -> int:
    half_extents = [extents[0], extents[1], height / 2]
    # Visual only unless solid: in the empty world the pair is relocated before it nears a
    # wall, and bodies without a collision shape cost the physics step nothing.
    visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half_extents, physicsClientId=client)
    collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=half_extents, physicsClientId=client) if solid else -1
    body = p.createMultiBody(0, collision, visual, [center[0], center[1], height / 2], physicsClientId=client)
    p.changeVisualShape(body, -1, textureUniqueId=p.loadTexture(texture_png, physicsClientId=client),
                        rgbaColor=[1, 1, 1, 1], physicsClientId=client)
    return body
