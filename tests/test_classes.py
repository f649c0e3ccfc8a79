"""Class tables: the shipped ones, `deeptrack relabel`, and `info --check` of labels against velocities."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.relabel import RelabelConfig
from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.dataset import check, open_pairs
from deeptrack_cli.data.episodes.layout import FORMAT_NAME as EPISODES_FORMAT
from deeptrack_cli.data.layout import IMAGE_DATASETS, PAIR_DATASETS, dataset_fingerprint
from deeptrack_cli.data.relabel import relabel
from deeptrack_cli.domain.classes import (
    PAPER_CLASSES,
    load_class_file,
    mislabelled,
    nearest_class,
    shipped_tables,
    validate_table,
)
from tests.conftest import tiny_config
from tests.test_collect_cli import TINY, assert_one_line_error

runner = CliRunner()
DEFAULTS = CollectConfig()
GRIDS = {"grid16": (4, 4), "grid24": (4, 6), "grid48": (6, 8)}


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


# -- the shipped tables ----------------------------------------------------------------------


def test_the_shipped_tables_load_inside_the_default_ranges():
    assert shipped_tables() == ("paper8", "grid16", "grid24", "grid48")
    for name, rows in zip(shipped_tables(), (8, 16, 24, 48), strict=True):
        table = load_class_file(name)
        assert table.shape == (rows, 2)
        validate_table(table, DEFAULTS.v_range, DEFAULTS.w_range, source=name)  # raises when outside or repeated
        np.testing.assert_allclose(np.sort(table[:, 1]), np.sort(-table[:, 1]), atol=1e-9)  # symmetric in w


def test_paper8_is_the_papers_table():
    np.testing.assert_array_equal(load_class_file("paper8"), np.asarray(PAPER_CLASSES))


@pytest.mark.parametrize("name", list(GRIDS))
def test_a_grid_table_tiles_the_ranges(name):
    table = load_class_file(name)
    n_v, n_w = GRIDS[name]
    (v_lo, v_hi), (w_lo, w_hi) = DEFAULTS.v_range, DEFAULTS.w_range
    cell = np.array([(v_hi - v_lo) / n_v, (w_hi - w_lo) / n_w])
    # 240 x 240 points, each inside one cell (never on a border): every class owns the same share
    fine = [(np.arange(240) + 0.5) / 240 * (hi - lo) + lo for lo, hi in (DEFAULTS.v_range, DEFAULTS.w_range)]
    velocity = np.stack(np.meshgrid(*fine, indexing="ij"), axis=-1).reshape(-1, 2)
    nearest = nearest_class(table, velocity)
    assert np.all(np.abs(velocity - table[nearest]) <= cell / 2 + 1e-6)
    assert set(np.bincount(nearest, minlength=len(table))) == {len(velocity) // len(table)}
    corners = np.array([[v, w] for v in DEFAULTS.v_range for w in DEFAULTS.w_range])  # the ranges' edges too
    assert np.all(np.abs(corners - table[nearest_class(table, corners)]) <= cell / 2 + 1e-6)


def test_a_name_is_a_shipped_table_and_a_path_a_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("grid16").write_text("0.2, 0.0\n0.5, 0.0\n")
    assert load_class_file("grid16").shape == (16, 2)
    assert load_class_file("./grid16").shape == (2, 2)
    assert load_class_file(Path("grid16")).shape == (2, 2)


def test_collect_takes_a_shipped_table_by_name(tmp_path):
    out = tmp_path / "d.h5"
    result = run("collect", "--out", out, "--positions", "1", "--pairs", "2", "--classes", "grid24", *TINY)
    assert result.exit_code == 0, result.output
    with h5py.File(out, "r") as f:
        np.testing.assert_array_equal(f.attrs["classes"], load_class_file("grid24"))
        assert json.loads(f.attrs["config"])["classes_file"] == "grid24"
    assert run("info", out, "--check").exit_code == 0


# -- relabel ---------------------------------------------------------------------------------


def relabelled(source: Path, folder: Path, classes: str) -> Path:
    out = folder / f"relabelled-{Path(classes).stem}.h5"
    result = run("relabel", "--data", source, "--classes", classes, "--out", out)
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.output
    return out


@pytest.fixture
def coarse_file(tmp_path) -> Path:
    path = tmp_path / "coarse.txt"
    path.write_text("# three classes, none turning\n0.1, 0.0\n0.3, 0.0\n0.5, 0.0\n")
    return path


@pytest.mark.parametrize("classes", ["grid16", "grid24", "grid48", "coarse"])
def test_relabel_labels_every_pair_with_the_nearest_class_of_its_velocity(tiny_dataset, tmp_path, classes,
                                                                          coarse_file):
    classes = str(coarse_file) if classes == "coarse" else classes
    table = load_class_file(classes)
    source_bytes = tiny_dataset.read_bytes()
    out = relabelled(tiny_dataset, tmp_path, classes)
    assert tiny_dataset.read_bytes() == source_bytes  # the source is left as it is
    with h5py.File(tiny_dataset, "r") as src, h5py.File(out, "r") as dst:
        np.testing.assert_array_equal(dst.attrs["classes"], table)
        config = json.loads(dst.attrs["config"])
        np.testing.assert_array_equal(config["classes"], table)
        assert config["classes_file"] == classes
        assert json.loads(dst.attrs["relabelled_from"])["fingerprint"] == dataset_fingerprint(src)
        assert dataset_fingerprint(dst) != dataset_fingerprint(src)
        assert sorted(dst["positions"]) == sorted(src["positions"])
        for name in src["positions"]:
            before, after = src["positions"][name], dst["positions"][name]
            velocity = after["velocity"][()]
            np.testing.assert_array_equal(after["label"][()], nearest_class(table, velocity))
            for dataset in PAIR_DATASETS:
                if dataset != "label":
                    np.testing.assert_array_equal(after[dataset][()], before[dataset][()])
            for dataset in IMAGE_DATASETS:  # the compressed chunks themselves, copied untouched
                for i in range(before[dataset].shape[0]):
                    chunk = (i, 0, 0, 0)
                    assert after[dataset].id.read_direct_chunk(chunk) == before[dataset].id.read_direct_chunk(chunk)
            assert dict(after.attrs) == dict(before.attrs)
    info = run("info", out, "--check")
    assert info.exit_code == 0, info.output
    assert "check: ok" in info.output
    summary = json.loads(run("info", out, "--json").output)
    assert len(summary["classes"]) == len(table) and sum(summary["histogram"]) == 9


def test_relabel_back_to_paper8_gives_the_collected_labels(tiny_dataset, tmp_path):
    fine = relabelled(tiny_dataset, tmp_path, "grid48")
    back = relabelled(fine, tmp_path, "paper8")
    with h5py.File(tiny_dataset, "r") as src, h5py.File(back, "r") as dst:
        for name in src["positions"]:
            np.testing.assert_array_equal(dst["positions"][name]["label"][()], src["positions"][name]["label"][()])
        np.testing.assert_array_equal(dst.attrs["classes"], src.attrs["classes"])


def test_relabel_makes_the_file_collect_makes_with_that_table(tiny_dataset, tmp_path):
    """Uniform sampling draws the same velocities whatever the table: same labels, same fingerprint."""
    grid = tuple(tuple(row) for row in load_class_file("grid16").tolist())
    collected = tmp_path / "collected.h5"
    collect(tiny_config(collected, classes=grid, classes_file="grid16"))
    out = relabelled(tiny_dataset, tmp_path, "grid16")
    with open_pairs(collected) as a, open_pairs(out) as b:
        assert dataset_fingerprint(a) == dataset_fingerprint(b)


def test_an_interrupted_relabel_leaves_no_file(tiny_dataset, tmp_path):
    out = tmp_path / "out.h5"

    def interrupt(done: int, total: int) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        relabel(RelabelConfig(data=str(tiny_dataset), classes="grid16", out=str(out)), on_progress=interrupt)
    assert list(tmp_path.iterdir()) == []


def test_relabel_replaces_an_existing_output_only_with_overwrite(tiny_dataset, tmp_path):
    out = tmp_path / "out.h5"
    out.write_text("an older result")
    assert_one_line_error(run("relabel", "--data", tiny_dataset, "--classes", "grid16", "--out", out),
                          "exists", "--overwrite")
    assert out.read_text() == "an older result"
    result = run("relabel", "--data", tiny_dataset, "--classes", "grid16", "--out", out, "--overwrite")
    assert result.exit_code == 0, result.output
    with open_pairs(out) as handle:
        assert check(handle) == []


# -- info --check: labels against velocities ---------------------------------------------------


def test_check_fails_on_a_tampered_label(tiny_dataset, tmp_path):
    bad = relabelled(tiny_dataset, tmp_path, "grid16")
    with h5py.File(bad, "r+") as f:
        label = f["positions/01/label"]
        label[1] = (label[1] + 8) % 16  # the class half the v range away
    result = run("info", bad, "--check")
    assert result.exit_code == 1
    assert "position 01: 1 of 3 labels differ from the nearest class of their velocity (pair 1:" in result.output


def test_check_accepts_the_collectors_label_of_a_velocity_rounded_across_a_border(tiny_dataset, tmp_path):
    """The collector labels the float64 command, the file stores it as float32: at a border both are right."""
    command = np.array([0.2, 0.1 - 1e-12])  # just nearer class 1 [0.2, 0.0] than class 2 [0.2, 0.2]
    table = np.asarray(PAPER_CLASSES)
    stored = command.astype(np.float32)
    assert nearest_class(table, command)[0] == 1 and nearest_class(table, stored)[0] == 2
    edge = tmp_path / "edge.h5"
    shutil.copy(tiny_dataset, edge)
    with h5py.File(edge, "r+") as f:
        f["positions/00/velocity"][0] = stored
        f["positions/00/label"][0] = nearest_class(table, command)[0]
    with open_pairs(edge) as handle:
        assert check(handle) == []
    assert len(mislabelled(table, stored[None], np.array([0]))) == 1  # class 0 is wrong at that velocity


# -- bad input: one line, exit 2, nothing written ----------------------------------------------


def without_velocity(source: Path, path: Path) -> Path:
    shutil.copy(source, path)
    with h5py.File(path, "r+") as f:
        del f["positions/01/velocity"]
    return path


def episodes_file(path: Path) -> Path:
    with h5py.File(path, "w") as f:
        f.attrs["format"] = EPISODES_FORMAT
        f.create_group("episodes")
    return path


def outside_file(path: Path) -> Path:
    path.write_text("0.2, 0.0\n0.6, 0.0\n")
    return path


@pytest.mark.parametrize(("case", "words"), [
    ("outside", ["outside.txt", "class 1 = [0.6, 0.0] is outside v in (0.0, 0.5]"]),
    ("no-velocity", ["stores no velocities", "position 01"]),
    ("episodes", ["takes a stop-and-go dataset", "is a continuous one"]),
    ("missing-classes", ["does not exist", "paper8, grid16, grid24, grid48"]),
    ("out-is-data", ["is the dataset being relabelled"]),
    ("no-classes", ["--classes is missing"]),
    ("no-out", ["--out is missing"]),
])
def test_bad_relabel_input(tiny_dataset, tmp_path, case, words):
    folder = tmp_path / "work"
    folder.mkdir()
    data, classes = Path(shutil.copy(tiny_dataset, folder / "d.h5")), "grid16"
    out: Path | None = folder / "out.h5"
    if case == "outside":
        classes = str(outside_file(tmp_path / "outside.txt"))
    elif case == "no-velocity":
        data = without_velocity(tiny_dataset, folder / "old.h5")
    elif case == "episodes":
        data = episodes_file(folder / "follow.h5")
    elif case == "missing-classes":
        classes = str(tmp_path / "missing.txt")
    elif case == "out-is-data":
        out = Path(f"{folder}/../{folder.name}/d.h5")  # another spelling of --data
    elif case == "no-out":
        out = None
    before = snapshot(folder)
    args = ["relabel", "--data", data]
    args += ["--classes", classes] if case != "no-classes" else []
    args += ["--out", out] if out is not None else []
    assert_one_line_error(run(*args), *words)
    assert snapshot(folder) == before  # no output, no temporary file, the source untouched


def test_relabel_refuses_a_dataset_of_exact_class_velocities(tmp_path):
    data = tmp_path / "classes.h5"
    collect(tiny_config(data, positions=1, pairs=2, sampling="classes"))
    assert_one_line_error(run("relabel", "--data", data, "--classes", "grid16", "--out", tmp_path / "out.h5"),
                          "--sampling classes")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["classes.h5"]


def test_collect_refuses_a_shipped_table_outside_its_ranges(tmp_path):
    result = run("collect", "--out", tmp_path / "d.h5", "--positions", "1", "--pairs", "1", "--v-range", "0.1,0.5",
                 "--classes", "grid16", *TINY)
    assert_one_line_error(result, "grid16", "outside v in (0.1, 0.5]")
    assert list(tmp_path.iterdir()) == []
