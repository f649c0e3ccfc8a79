"""Several pair networks answering as one: each sees the pair its own way, their answers are averaged.

The whole band of rows and a window around the target read different positions best (the
whole band the near ones, the window the far ones, docs/training.md); averaging the two
networks' class probabilities keeps what each reads best. Every member keeps its own config,
so each prepares the pair as it was trained (its band, its window) from the same full frames.
Regression outputs that every member has are averaged as they are.
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.model.inference import PairPredictor, class_probabilities
from deeptrack_cli.model.network import CLASS_LOGITS, DeepTrackNet
from deeptrack_cli.model.runtime import Runtime, pick_runtime


def average_answers(answers: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The members' named outputs for the same pairs as one answer.

    Class logits become the logarithm of the mean class probability; any other output that
    every member gives is averaged; an output some member lacks is left out. One answer is
    returned as it is.
    """
    if not answers:
        raise ValueError("no answers to average")
    if len(answers) == 1:
        return answers[0]  # one network's answer stands as it is
    shared = [name for name in answers[0] if all(name in answer for answer in answers)]
    averaged = {}
    for name in shared:
        if name == CLASS_LOGITS:
            mean = np.mean([class_probabilities(answer) for answer in answers], axis=0)
            averaged[name] = np.log(np.clip(mean, 1e-12, None)).astype(np.float32)
        else:
            averaged[name] = np.mean([answer[name] for answer in answers], axis=0).astype(np.float32)
    return averaged


class EnsemblePredictor:
    """What ``PairPredictor`` is for one network, for several: one pair of full-size frames at a time."""

    def __init__(self, members: list[DeepTrackNet], runtime: Runtime | None = None):
        runtime = runtime or pick_runtime()
        self.members = [PairPredictor(model, runtime) for model in members]

    @property
    def seconds(self) -> float:
        """Time spent in the networks (and their windows), summed over calls and members."""
        return sum(member.seconds for member in self.members)

    def __call__(self, frame1: np.ndarray, frame2: np.ndarray,
                 own_velocity: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Named outputs for one pair of RGB frames of any size, each without the batch axis."""
        answers = [member(frame1, frame2, own_velocity) for member in self.members]
        mean = average_answers([{name: value[None] for name, value in answer.items()} for answer in answers])
        return {name: value[0] for name, value in mean.items()}
