"""Obstacle kinds: a new one is its module and its registration, nothing else; the pedestal table is one."""

from __future__ import annotations

import ast
import dataclasses
import json
import math
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.sim import ArenaConfig, CameraConfig, SimConfig
from deeptrack_cli.configs.world import WorldSpec, store_world, stored_world
from deeptrack_cli.envs.free_range import MAX_RANGE, bin_bearings, free_ranges
from deeptrack_cli.envs.worlds import draw_world
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.sim.bullet import p
from deeptrack_cli.sim.obstacle_kinds import base
from deeptrack_cli.sim.obstacle_kinds.base import PALETTE, Obstacle, register
from deeptrack_cli.sim.obstacle_kinds.table import LEG_RADIUS, TOP_THICKNESS
from deeptrack_cli.sim.obstacles import lay_out
from deeptrack_cli.sim.rays import to_box
from deeptrack_cli.sim.robot import HEIGHT, urdf_path
from deeptrack_cli.sim.room import RoomLook
from deeptrack_cli.sim.scene import Layout, Scene
from deeptrack_cli.streams import BENCHMARK, stream

PACKAGE = Path(__file__).parents[1] / "deeptrack_cli"
HFOV = 60.0
REL = np.array([2.0, 0.2, 0.1])
SMALL = dataclasses.replace(SimConfig(), camera=CameraConfig(width=160, height=120))
CRATE = 0.25  # m, the throwaway kind's half side


class Crate:
    """An axis-aligned square crate of one size: a kind the package does not have, defined here alone."""

    name = "crate"

    def draw(self, rng: np.random.Generator, place: base.Place) -> Obstacle:
        x, y = place(CRATE * math.sqrt(2))
        return Obstacle(self.name, x, y, 0.0, (CRATE, CRATE), 0.5, PALETTE[int(rng.integers(len(PALETTE)))])

    def footprint(self, crate: Obstacle) -> float:
        return CRATE * math.sqrt(2)

    def floor_hit(self, crate: Obstacle, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        return to_box(origin, direction, np.array([crate.x, crate.y]), 0.0, crate.half)

    def build(self, client: int, crate: Obstacle) -> int:
        extents = [CRATE, CRATE, crate.height / 2]
        collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=extents, physicsClientId=client)
        visual = p.createVisualShape(p.GEOM_BOX, halfExtents=extents, rgbaColor=[*crate.color, 1.0],
                                     physicsClientId=client)
        return p.createMultiBody(0, collision, visual, [crate.x, crate.y, crate.height / 2], physicsClientId=client)


@pytest.fixture
def crate(monkeypatch):
    """The crate registered for one test; the package's registry as it was afterwards."""
    monkeypatch.setattr(base, "KINDS", dict(base.KINDS))
    register(Crate())
    return "crate"


def table(x: float, y: float, height: float = 0.6, half=(0.4, 0.4), yaw: float = 0.0) -> Obstacle:
    return Obstacle("table", x, y, yaw, half, height, (0.55, 0.35, 0.2))


def fixed_room(*obstacles: Obstacle) -> Layout:
    return Layout(RoomLook.of_arena(SMALL.arena), tuple(obstacles))


def test_a_kind_registered_outside_the_package_is_laid_out_kept_clear_of_scanned_built_and_hit(crate):
    drawn = lay_out(stream(5), ArenaConfig(), 6, (crate,))
    assert [o.shape for o in drawn] == [crate] * 6
    world = draw_world(WorldSpec("single", obstacle_kinds=(crate, "pillar")), SimConfig(), 0, 3, BENCHMARK, REL)
    assert {o.shape for o in world.layout.obstacles} == {crate, "pillar"}
    assert all(radius == pytest.approx(CRATE * math.sqrt(2))
               for (_, _, radius), o in zip(world.room.obstacles, world.layout.obstacles, strict=True)
               if o.shape == crate)
    ahead = Obstacle(crate, 1.5, 0.0, 0.0, (CRATE, CRATE), 0.5, PALETTE[1])
    scan = free_ranges(np.zeros(3), 5.0, [ahead], [], HFOV)
    assert scan[np.argmin(np.abs(bin_bearings(HFOV)))] == pytest.approx(1.5 - CRATE, abs=0.01)
    with Scene(SMALL, fixed_room(ahead)) as scene:
        scene.follower.place(np.zeros(3))
        _, ids = scene.capture_ids()
        assert (ids == scene.obstacles[0]).sum() > 100
        scene.drive(scene.follower, 0.4, 0.0, 3.0)
        assert scene.touched_by(scene.follower) == "obstacle"


def test_no_module_outside_the_kinds_tells_one_kind_from_another():
    names = set(base.KINDS)
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if "obstacle_kinds" in path.parts:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Compare) and any(
                    isinstance(side, ast.Constant) and side.value in names for side in [node.left, *node.comparators]):
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    assert not found, f"a kind is told apart outside sim/obstacle_kinds/: {found}"


def test_the_robot_height_is_the_top_of_its_description():
    link = ElementTree.parse(urdf_path()).getroot().find("link[@name='base_link']")
    tops = []
    for visual in link.findall("visual"):
        z = float(visual.find("origin").get("xyz").split()[2])
        shape = visual.find("geometry")[0]
        half = float(shape.get("length")) / 2 if shape.tag == "cylinder" else float(shape.get("size").split()[2]) / 2
        tops.append(z + half)
    assert max(tops) == pytest.approx(HEIGHT, abs=1e-9)
    assert SimConfig().camera.mount_z < HEIGHT  # the camera looks under any top the robot passes under


def test_a_robot_passes_under_a_table_and_meets_its_leg_a_low_table_at_its_top():
    ahead = table(1.5, 0.0)
    assert ahead.height - TOP_THICKNESS > HEIGHT and ahead.radius == LEG_RADIUS
    bearings = np.degrees(bin_bearings(HFOV))
    scan = free_ranges(np.zeros(3), 5.0, [ahead], [], HFOV)
    assert scan[np.argmin(np.abs(bearings))] == pytest.approx(1.5 - LEG_RADIUS, abs=0.01)  # the leg's face
    under_the_top = np.abs(bearings - math.degrees(math.atan2(0.3, 1.5))) < 3
    assert (scan[under_the_top] == MAX_RANGE).all()  # the floor goes on under the top
    low = table(1.5, 0.0, height=HEIGHT)  # its underside lower than the robot's top: a box of the top's size
    assert low.radius == pytest.approx(math.hypot(0.4, 0.4))
    low_scan = free_ranges(np.zeros(3), 5.0, [low], [], HFOV)
    assert low_scan[np.argmin(np.abs(bearings))] == pytest.approx(1.5 - 0.4, abs=0.01)
    assert (low_scan[under_the_top] < 1.5).all()


def test_a_robot_drives_under_a_table_top_without_touching_it_and_into_its_leg():
    for leg_y, hits in ((0.4, None), (0.0, "obstacle")):
        with Scene(SMALL, fixed_room(table(1.0, leg_y))) as scene:
            scene.follower.place(np.zeros(3))
            scene.drive(scene.follower, 0.5, 0.0, 3.0)
            assert scene.touched_by(scene.follower) == hits
            if hits is None:
                assert scene.follower.pose()[0] > 1.3  # it drove on under the top
            else:
                assert scene.follower.pose()[0] < 1.0 - LEG_RADIUS  # stopped at the leg


def _frame_ids(*obstacles: Obstacle, target: np.ndarray) -> tuple[np.ndarray, Scene]:
    with Scene(SMALL, fixed_room(*obstacles)) as scene:
        scene.follower.place(np.zeros(3))
        scene.target.place(target)
        return scene.capture_ids()[1], scene


def test_a_table_shows_hides_what_stands_behind_it_at_its_height_and_not_a_robot_under_it():
    tall = Obstacle("box", 3.2, 0.0, 0.0, (0.2, 0.8), 1.2, (0.15, 0.45, 0.75))
    centre_row = SMALL.camera.height / 2  # the camera looks level: rows above it are above the camera
    for under, leg_in_the_way in ((np.array([1.65, 0.35, 1.5]), False), (np.array([1.65, 0.0, 1.5]), True)):
        with_table, scene = _frame_ids(table(1.4, 0.0), tall, target=under)
        without, bare = _frame_ids(tall, target=under)
        table_body, tall_with, target_with = scene.obstacles[0], scene.obstacles[1], scene.target.body
        assert (with_table == table_body).sum() > 500
        seen, seen_bare = (with_table == target_with).sum(), (without == bare.target.body).sum()
        assert seen_bare > 200
        if leg_in_the_way:
            assert 0.4 * seen_bare < seen < seen_bare  # the leg hides a stripe of it, the top nothing
        else:
            assert seen == seen_bare  # under the top, beside the leg: seen whole
        hidden = (without == bare.obstacles[0]) & (with_table != tall_with)  # what hides the box behind it
        below = np.broadcast_to(np.arange(SMALL.camera.height)[:, None] > centre_row, hidden.shape)
        leg_columns = ((with_table == table_body) & below).any(axis=0)  # below the camera, only the leg shows
        assert (hidden & ~below).sum() > 200  # the top hides it above the camera's height
        assert not (hidden & below)[:, ~leg_columns].any()  # below, nothing but the leg's stripe


def test_a_world_of_tables_draws_them_keeps_clear_of_their_legs_and_scans_them():
    spec = WorldSpec("single", obstacle_kinds=("table",))
    world = draw_world(spec, SimConfig(), 0, 0, BENCHMARK, REL)
    assert [o.shape for o in world.layout.obstacles] == ["table"] * 6
    assert all(radius == LEG_RADIUS for _, _, radius in world.room.obstacles)
    assert all(o.height - TOP_THICKNESS > HEIGHT for o in world.layout.obstacles)
    mixed = [draw_world(WorldSpec("single", obstacle_kinds=("box", "pillar", "table")), SimConfig(), 0, k,
                        BENCHMARK, REL) for k in range(4)]
    assert {o.shape for w in mixed for o in w.layout.obstacles} == {"box", "pillar", "table"}
    for leg in world.layout.obstacles:  # each table's leg from 1 m: the scan's middle reads its face, not the top's
        pose = np.array([leg.x - 1.0, leg.y, 0.0])
        scan = free_ranges(pose, world.room.half, world.layout.obstacles, [], HFOV)
        assert scan[np.argmin(np.abs(bin_bearings(HFOV)))] == pytest.approx(1.0 - LEG_RADIUS, abs=0.01)


def test_the_default_kinds_are_left_out_of_the_stored_world_and_others_round_trip():
    assert "obstacle_kinds" not in store_world({}, WorldSpec("single"))["world"]
    assert "obstacle_kinds" not in WorldSpec("ambiguous", obstacles=3).stored()
    tables = WorldSpec("single", obstacle_kinds=("table", "box"))
    stored = json.loads(json.dumps(store_world({}, tables)))
    assert stored["world"]["obstacle_kinds"] == ["table", "box"] and stored_world(stored) == tables
    assert tables.describe() == "single: a drawn room, 6 obstacles (table, box)"


@pytest.mark.parametrize(("options", "words"), [
    ({"obstacle_kinds": ()}, ["--obstacle-kinds names no kind"]),
    ({"obstacle_kinds": ("table", "table")}, ["--obstacle-kinds table,table names a kind twice"]),
    ({"world": "empty", "obstacle_kinds": ("table",)}, ["draws nothing in a world without obstacles"]),
    ({"obstacles": 0, "obstacle_kinds": ("table",)}, ["draws nothing"]),
])
def test_bad_kinds_are_one_line(options, words):
    with pytest.raises(UserInputError) as error:
        WorldSpec(**{"world": "single", **options})
    assert all(word in str(error.value) for word in words) and "\n" not in str(error.value)


def test_an_unknown_kind_is_one_line_with_exit_2_and_leaves_nothing(tmp_path):
    result = CliRunner().invoke(app, ["track", "--mode", "continuous", "--world", "single", "--obstacle-kinds",
                                      "box,stool", "--out", str(tmp_path / "t")])
    assert result.exit_code == 2 and "--obstacle-kinds 'stool' is unknown; use some of box, pillar, table" \
        in result.output
    assert not (tmp_path / "t").exists()
    result = CliRunner().invoke(app, ["collect", "--world", "single", "--obstacle-kinds", "stool", "--positions", "1",
                                      "--out", str(tmp_path / "c.h5")])
    assert result.exit_code == 2 and "'stool' is unknown" in result.output and not list(tmp_path.iterdir())


def test_the_expert_follows_for_an_episode_among_tables(tmp_path):
    out = tmp_path / "t"
    result = CliRunner().invoke(app, ["track", "--mode", "continuous", "--world", "single", "--obstacle-kinds",
                                      "table", "--policies", "expert", "--episodes", "1", "--seconds", "4",
                                      "--image-size", "64x48", "--workers", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert json.loads((out / "config.json").read_text())["track"]["world"]["obstacle_kinds"] == ["table"]
    expert = json.loads((out / "track.json").read_text())["summary"]["expert"]
    assert expert["time_tracked_s"]["mean"] > 0 and expert["collision"]["mean"] == 0.0
