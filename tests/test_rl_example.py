"""The RL example trains stable-baselines3 PPO on deeptrack/Follow-v0 end to end."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
EXAMPLE = Path(__file__).parents[1] / "examples" / "ppo_follow.py"


def test_ppo_trains_on_the_follow_world_for_a_few_hundred_steps(tmp_path):
    spec = importlib.util.spec_from_file_location("ppo_follow", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = module.main(["--timesteps", "256", "--n-steps", "128", "--image-size", "64x48", "--seconds", "3",
                       "--out", str(tmp_path / "ppo")])
    summary = json.loads((out / "summary.json").read_text())
    assert (out / "ppo_follow.zip").is_file()
    assert summary["episodes"] >= 1 and all(-31.0 <= r <= 31.0 for r in summary["returns"])
