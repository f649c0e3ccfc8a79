"""From camera frames to the network's answers: the preprocessing training used, and prediction.

The closed loop and any deployment code need only this module and the checkpoint loader.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.model.network import CLASS_LOGITS, POSE, VELOCITY, VELOCITY_SCALE, DeepTrackNet
from deeptrack_cli.model.runtime import Runtime, pick_runtime, to_input
from deeptrack_cli.model.window import mirror_views, network_pair, resize_square


def own_velocity_input(velocity: np.ndarray, runtime: Runtime) -> torch.Tensor:
    """The follower's own [v, w] (N, 2) as the network takes it: in units of VELOCITY_SCALE."""
    scaled = np.asarray(velocity, dtype=np.float32) / np.asarray(VELOCITY_SCALE, dtype=np.float32)
    return torch.from_numpy(np.ascontiguousarray(scaled)).to(runtime.device)


def hint_input(hint: np.ndarray | None, runtime: Runtime) -> torch.Tensor | None:
    """The target hint (N, 3) [distance m, bearing rad, known] as the network takes it (as it is)."""
    if hint is None:
        return None
    return torch.from_numpy(np.ascontiguousarray(hint, dtype=np.float32)).to(runtime.device)


@torch.no_grad()
def predict(model: DeepTrackNet, image1: np.ndarray, image2: np.ndarray, runtime: Runtime,
            batch_size: int = 64, own_velocity: np.ndarray | None = None,
            hint: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Every named output for pairs already at the input size ((N, S, S, 3) uint8), in order, as float32.

    ``own_velocity`` (N, 2): the follower's [v, w] between the frames, and ``hint`` (N, 3): where
    the target is expected, for a network that takes them.
    """
    model.eval()
    chunks: dict[str, list[np.ndarray]] = {name: [] for name in model.output_names}
    for start in range(0, len(image1), batch_size):
        sl = slice(start, start + batch_size)
        own = None if own_velocity is None else own_velocity_input(own_velocity[sl], runtime)
        expected = None if hint is None else hint_input(hint[sl], runtime)
        with runtime.autocast():
            outputs = model(to_input(image1[sl], runtime), to_input(image2[sl], runtime), own, expected)
        for name, value in outputs.items():
            chunks[name].append(value.float().cpu().numpy())
    return {name: np.concatenate(parts) if parts else np.zeros((0, model.config.num_classes), np.float32)
            for name, parts in chunks.items()}


def class_probabilities(outputs: dict[str, np.ndarray]) -> np.ndarray:
    """Softmax of the class logits, (N, K)."""
    return torch.softmax(torch.from_numpy(outputs[CLASS_LOGITS]), dim=1).numpy()


def mirror_class_index(classes: np.ndarray) -> np.ndarray:
    """For each class, the class its mirror image (w -> -w) falls in (itself mirrored, for a symmetric table)."""
    table = np.asarray(classes, dtype=np.float64)
    return nearest_class(table, table * np.array([1.0, -1.0]))


def unmirror(outputs: dict[str, np.ndarray], classes: np.ndarray) -> dict[str, np.ndarray]:
    """Outputs for mirrored pairs, read back as answers for the pairs themselves."""
    back = dict(outputs)
    if CLASS_LOGITS in outputs:
        probabilities = class_probabilities(outputs)
        moved = np.zeros_like(probabilities)
        for k, target in enumerate(mirror_class_index(classes)):
            moved[:, target] += probabilities[:, k]  # the mirrored pair's class k is the pair's class target
        back[CLASS_LOGITS] = np.log(np.clip(moved, 1e-12, None))
    if VELOCITY in outputs:
        back[VELOCITY] = outputs[VELOCITY] * np.array([1.0, -1.0], dtype=np.float32)
    if POSE in outputs:
        back[POSE] = outputs[POSE] * np.array([1.0, -1.0, -1.0], dtype=np.float32)
    return back


def predict_mirror_averaged(model: DeepTrackNet, image1: np.ndarray, image2: np.ndarray, runtime: Runtime,
                            classes: np.ndarray, batch_size: int = 64) -> dict[str, np.ndarray]:
    """Test-time augmentation: each pair's answer averaged with its mirrored pair's, mirrored back.

    Class probabilities are averaged (the logits returned are their logarithm); regression
    answers are averaged as they are. Twice the inference time of ``predict``.
    """
    return with_mirror_average(model, predict(model, image1, image2, runtime, batch_size), image1, image2, runtime,
                               classes, batch_size)


def with_mirror_average(model: DeepTrackNet, plain: dict[str, np.ndarray], image1: np.ndarray, image2: np.ndarray,
                        runtime: Runtime, classes: np.ndarray, batch_size: int = 64) -> dict[str, np.ndarray]:
    """``plain`` (``predict``'s outputs for these pairs) averaged with the mirrored pairs' answers."""
    coords = model.config.window_coords
    flipped = predict(model, mirror_views(image1, coords), mirror_views(image2, coords), runtime, batch_size)
    mirrored = unmirror(flipped, classes)
    averaged = {}
    for name, value in plain.items():
        if name == CLASS_LOGITS:
            mean = (class_probabilities(plain) + np.exp(mirrored[name])) / 2
            averaged[name] = np.log(np.clip(mean, 1e-12, None)).astype(np.float32)
        else:
            averaged[name] = ((value + mirrored[name]) / 2).astype(np.float32)
    return averaged


def predict_pairs(model: DeepTrackNet, image1: np.ndarray, image2: np.ndarray, runtime: Runtime,
                  classes: np.ndarray, test_mirror: bool = False) -> dict[str, np.ndarray]:
    """Named outputs for held-out pairs: ``predict``, or with ``test_mirror`` its mirror-averaged answer."""
    if test_mirror:
        return predict_mirror_averaged(model, image1, image2, runtime, classes)
    return predict(model, image1, image2, runtime)


def velocity_answer(outputs: dict[str, np.ndarray]) -> np.ndarray:
    """The velocity head's [v, w] (N, 2) in m/s and rad/s."""
    return np.atleast_2d(outputs[VELOCITY]) * np.asarray(VELOCITY_SCALE, dtype=np.float32)


def answer_classes(outputs: dict[str, np.ndarray], classes: np.ndarray) -> np.ndarray:
    """The network's class of each pair: the class head's, or the class nearest the velocity head's answer."""
    if CLASS_LOGITS in outputs:
        return np.atleast_2d(outputs[CLASS_LOGITS]).argmax(1)
    return nearest_class(classes, velocity_answer(outputs))


def answer_velocities(outputs: dict[str, np.ndarray], classes: np.ndarray) -> np.ndarray:
    """The [v, w] the network answers (N, 2): the velocity head's, or its class's velocity."""
    if VELOCITY in outputs:
        return velocity_answer(outputs)
    return np.asarray(classes, dtype=np.float32)[answer_classes(outputs, classes)]


class PairPredictor:
    """One network answering one pair of full-size frames at a time (what a follower needs)."""

    def __init__(self, model: DeepTrackNet, runtime: Runtime | None = None):
        self.runtime = runtime or pick_runtime()
        self.model = model.to(self.runtime.device, memory_format=torch.channels_last).eval()
        self.seconds = 0.0  # time spent in the network, summed over calls

    @property
    def input_size(self) -> int:
        return self.model.config.input_size

    @property
    def input_rows(self) -> tuple[float, float]:
        """The band of a frame's rows the network sees (fractions of its height)."""
        return tuple(self.model.config.input_rows)

    @property
    def heads(self) -> tuple[str, ...]:
        """The network's outputs (the follower reads a free-range scan where it has that head)."""
        return tuple(self.model.config.heads)

    @property
    def windowed(self) -> bool:
        """True when the network sees a window around the target: a pair is then prepared as a whole
        (the window is placed from its first frame), not one frame at a time."""
        return bool(self.model.config.window)

    def prepare(self, frame: np.ndarray) -> np.ndarray:
        """One RGB frame of any size as a network without a window takes it (its band of rows, resized)."""
        if self.windowed:
            raise ValueError("this network sees a window placed from the pair's first frame: "
                             "use prepare_pair(frame1, frame2)")
        return resize_square(frame, self.input_size, self.model.config.input_rows)

    def prepare_pair(self, frame1: np.ndarray, frame2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Both frames as the network takes them (with its window, where it has one)."""
        image1, image2, _ = network_pair(frame1, frame2, self.model.config)
        return image1, image2

    def __call__(self, frame1: np.ndarray, frame2: np.ndarray,
                 own_velocity: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Named outputs for one pair of RGB frames of any size, each without the batch axis."""
        started = time.perf_counter()
        answer = self._answer(*self.prepare_pair(frame1, frame2), own_velocity)
        self.seconds += time.perf_counter() - started
        return answer

    def answer_prepared(self, image1: np.ndarray, image2: np.ndarray, own_velocity: np.ndarray | None = None,
                        hint: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The same for a pair already ``prepare``d (what a frame buffer keeps); ``hint`` (3,):
        where the target is expected, for a network that takes it."""
        started = time.perf_counter()
        answer = self._answer(image1, image2, own_velocity, hint)
        self.seconds += time.perf_counter() - started
        return answer

    @property
    def takes_hint(self) -> bool:
        """True when the network takes where the target is expected (``ModelConfig.target_hint``)."""
        return bool(self.model.config.target_hint)

    @torch.no_grad()
    def _answer(self, image1: np.ndarray, image2: np.ndarray, own_velocity: np.ndarray | None,
                hint: np.ndarray | None = None) -> dict[str, np.ndarray]:
        own = None if own_velocity is None else own_velocity_input(np.asarray(own_velocity)[None], self.runtime)
        if self.takes_hint and hint is None:
            hint = np.zeros(3, np.float32)  # nothing expected
        expected = hint_input(np.asarray(hint, np.float32)[None], self.runtime) if self.takes_hint else None
        with self.runtime.autocast():
            outputs = self.model(to_input(image1[None], self.runtime), to_input(image2[None], self.runtime), own,
                                 expected)
        return {name: value.float()[0].cpu().numpy() for name, value in outputs.items()}
