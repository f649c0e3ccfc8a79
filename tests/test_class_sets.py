"""The class-set comparison (benchmarks/class_sets.py) end to end on a tiny dataset, and its report section."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.domain.classes import load_class_file, nearest_class
from deeptrack_cli.reproduce.report import CLASS_SETS_DIR, CLASS_SETS_SECTION, class_sets_section

ROOT = Path(__file__).resolve().parents[1]


def test_class_sets_compares_tables_and_reports_them(tiny_dataset, tmp_path):
    run = tmp_path / "run"
    out = run / CLASS_SETS_DIR
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "class_sets.py"), "--data", str(tiny_dataset),
                             "--out", str(out), "--preset", "tiny", "--epochs", "1", "--folds", "3",
                             "--tables", "paper8,grid16", "--json", str(tmp_path / "results.json")],
                            capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    payload = json.loads((out / "class_sets.json").read_text())
    assert payload == json.loads((tmp_path / "results.json").read_text())
    assert [row["classes"] for row in payload["rows"]] == [8, 16]
    assert not (out / "data-paper8.h5").exists()  # the dataset's own table needs no relabelled copy
    with h5py.File(out / "data-grid16.h5") as relabelled:  # the other table's labels: the nearest class
        group = relabelled["positions"]["00"]
        assert np.array_equal(group["label"][()], nearest_class(load_class_file("grid16"), group["velocity"][()]))
    for row in payload["rows"]:
        for method in ("classification", "regression"):
            assert len(row[method]["accuracy_per_fold"]) == 3
            assert all(0.0 <= a <= 1.0 for a in row[method]["accuracy_per_fold"])
        assert len(row["classification"]["single_view_accuracy_per_fold"]) == 3  # mirror-averaged by default
    # one regression serves every table: the same answers, so the same RMSE and time in each row
    regression = [row["regression"] for row in payload["rows"]]
    assert regression[0]["v_rmse"] == regression[1]["v_rmse"] and regression[0]["seconds"] == regression[1]["seconds"]
    section = "\n".join(class_sets_section(run))
    assert f"## {CLASS_SETS_SECTION}" in section
    assert "| 16 (`grid16`) | regression |" in section and (run / CLASS_SETS_DIR / "class_sets.png").is_file()
    assert class_sets_section(tmp_path) == []  # a run without the comparison has no such section
