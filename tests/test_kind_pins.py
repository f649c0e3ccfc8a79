"""cv and evaluate on a tiny stop-and-go dataset and a tiny continuous one, pinned bit for bit.

The pins were made before the two dataset kinds shared one cross-validation, one evaluate and
one pairs module (per numeric platform, tests/pins.py): moving that code must not move a
figure of Table 1, of the follower's table or of `evaluate`.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from tests.pins import pins

PIN_FILE = "kind_fingerprints.json"
FAST = ["--batch-size", "8", "--threads", "1"]
PAIRS_CV = ["--folds", "2", "--epochs", "2", "--preset", "tiny", "--lr-start", "0.05", "--lr-end", "0.005", *FAST]
EPISODES_CV = ["--folds", "3", "--epochs", "1", "--preset", "follower-tiny", *FAST]
PATH_KEYS = ("model", "data")  # evaluate's JSON names the files it read; where they lie is no figure

runner = CliRunner()


def digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def invoke(*args) -> str:
    result = runner.invoke(app, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result.stdout


def cv_fingerprints(data: Path, out: Path, options: list[str]) -> dict[str, str]:
    """What `cv` prints and every table it writes (cv.json, cv.csv, per_class.csv, each fold's result)."""
    printed = invoke("cv", "--data", data, "--out", out, *options).replace(str(out), "OUT")
    found = {"printed": digest(printed)}
    for path in sorted(out.glob("*.csv")) + [out / "cv.json"] + sorted(out.glob("fold_*/fold_result.json")):
        found[str(path.relative_to(out))] = digest(path.read_text())
    return found


def evaluate_fingerprints(model: Path, data: Path, json_path: Path, *options: str) -> dict[str, str]:
    printed = invoke("evaluate", "--model", model, "--data", data, "--json", json_path, *options)
    payload = {k: v for k, v in json.loads(json_path.read_text()).items() if k not in PATH_KEYS}
    return {"printed": digest(printed), "json": digest(json.dumps(payload, sort_keys=True))}


def check(kind: str, found: dict[str, dict[str, str]]) -> None:
    expected = pins(PIN_FILE)[kind]
    changed = {name for name in expected.keys() | found.keys() if expected.get(name) != found.get(name)}
    assert not changed, f"{kind}: these outputs changed: {sorted(changed)}\nnow {json.dumps(found, indent=1)}"


def test_cv_and_evaluate_on_a_pair_dataset_keep_their_figures(learnable_dataset, tmp_path):
    found = {"cv": cv_fingerprints(learnable_dataset, tmp_path / "cv", PAIRS_CV)}
    model = tmp_path / "cv" / "fold_1" / "weights" / "last.pt"
    found["evaluate"] = evaluate_fingerprints(model, learnable_dataset, tmp_path / "e.json", "--positions", "2,3")
    check("pairs", found)


def test_cv_and_evaluate_on_a_continuous_dataset_keep_their_figures(tiny_episodes, tiny_follower, tmp_path):
    found = {"cv": cv_fingerprints(tiny_episodes, tmp_path / "cv", EPISODES_CV)}
    found["evaluate"] = evaluate_fingerprints(tiny_follower, tiny_episodes, tmp_path / "e.json", "--positions", "2")
    check("episodes", found)
