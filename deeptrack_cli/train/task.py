"""What a training target needs, in one object per head: targets, loss, metrics, the mirror.

The network answers named outputs; a task reads the one it trains. A new head (relative
pose, continuous velocity) is a new output in ``model.network`` and a new task here; the
trainer, cross-validation and evaluation loop over tasks and need no change.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.model.network import CLASS_LOGITS
from deeptrack_cli.model.window import mirror_views


@dataclass
class Batch:
    """Pairs as the trainer feeds them: NHWC uint8 images and the ground truth beside them."""

    image1: np.ndarray
    image2: np.ndarray
    label: np.ndarray  # (N,) the paper's class of the commanded velocity
    velocity: np.ndarray  # (N, 2) the commanded [v, w]
    # continuous datasets only (train/episode_pairs.py)
    pose: np.ndarray | None = None  # (N, 3) [distance, bearing, heading] in the second frame
    own_velocity: np.ndarray | None = None  # (N, 2) the follower's [v, w] between the frames (a network input)
    visible: np.ndarray | None = None  # (N,) the target is in the second frame
    visible_first: np.ndarray | None = None  # (N,) ... and in the first
    # (N, FREE_RANGE_BINS) the true free range of the second frame's view, m (a drawn world's pairs; NaN elsewhere)
    free_range: np.ndarray | None = None
    # (N, 3) [distance m, bearing rad, known] where the target is expected, for a network with a
    # target hint (train/hints.py)
    hint: np.ndarray | None = None


def mirror_batch(batch: Batch, flip: np.ndarray, tasks: list[Task], coords: bool = False) -> Batch:
    """The horizontal mirror of the pairs where ``flip`` is set: both images flipped, w -> -w.

    The velocity is negated in w once, as are the follower's own w and the target's bearing
    and heading (the lateral position) where a batch has them; each task says what the mirror
    does to any other target of its own. ``coords``: the images carry the window's frame
    coordinates (model/window.py), whose x runs the other way in the mirror.
    """
    if not flip.any():
        return batch
    image1, image2 = batch.image1.copy(), batch.image2.copy()
    image1[flip], image2[flip] = mirror_views(image1[flip], coords), mirror_views(image2[flip], coords)
    velocity = batch.velocity.copy()
    velocity[flip, 1] *= -1.0
    mirrored = dataclasses.replace(batch, image1=image1, image2=image2, label=batch.label.copy(), velocity=velocity)
    if batch.own_velocity is not None:
        mirrored.own_velocity = batch.own_velocity.copy()
        mirrored.own_velocity[flip, 1] *= -1.0  # the follower's turn is mirrored too
    if batch.pose is not None:
        mirrored.pose = batch.pose.copy()
        mirrored.pose[flip, 1:] *= -1.0  # bearing and heading change sign; the distance does not
    if batch.hint is not None:
        mirrored.hint = batch.hint.copy()
        mirrored.hint[flip, 1] *= -1.0  # the expected bearing too
    for task in tasks:
        task.mirror(mirrored, flip)
    return mirrored


class Task:
    """One head's training target."""

    output: str  # the network output it reads

    def targets(self, batch: Batch, device: torch.device) -> torch.Tensor:
        raise NotImplementedError

    def loss(self, outputs: dict[str, torch.Tensor], targets: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def mirror(self, batch: Batch, flip: np.ndarray) -> None:
        """Change ``batch``'s targets in place for the mirrored pairs (the velocity is already mirrored)."""

    def correct(self, outputs: dict[str, torch.Tensor], batch: Batch) -> int:
        """Pairs answered right, for a running accuracy while training."""
        raise NotImplementedError

    def evaluate(self, outputs: dict[str, np.ndarray], label: np.ndarray) -> dict[str, float]:
        """Held-out figures from predicted outputs (numpy, float32)."""
        raise NotImplementedError


class ClassTask(Task):
    """The paper's head: cross-entropy on the velocity class.

    Soft labels weigh each class by exp(-d^2 / 2s^2), d the distance of the commanded velocity
    to the class in (v, w): a pair near a class border is told so, instead of being pushed
    all the way to one side of a border it barely crossed. Their argmax is the paper's label.
    """

    output = CLASS_LOGITS

    def __init__(self, classes: np.ndarray, softness: float, weight: float = 1.0):
        self.classes = np.asarray(classes, dtype=np.float64)
        self.softness = softness
        self.weight = weight  # of this loss among several heads (the paper's network has only this one)
        self._loss = nn.CrossEntropyLoss()

    def soft_labels(self, velocity: np.ndarray) -> np.ndarray:
        distance2 = ((velocity[:, None, :] - self.classes[None]) ** 2).sum(axis=2)
        logit = -distance2 / (2 * self.softness**2)
        weights = np.exp(logit - logit.max(axis=1, keepdims=True))
        return (weights / weights.sum(axis=1, keepdims=True)).astype(np.float32)

    def targets(self, batch: Batch, device: torch.device) -> torch.Tensor:
        if self.softness == 0:
            return torch.from_numpy(batch.label).to(device)
        return torch.from_numpy(self.soft_labels(batch.velocity)).to(device)

    def loss(self, outputs: dict[str, torch.Tensor], targets: torch.Tensor) -> torch.Tensor:
        loss = self._loss(outputs[self.output].float(), targets)
        return loss if self.weight == 1.0 else self.weight * loss

    def mirror(self, batch: Batch, flip: np.ndarray) -> None:
        batch.label[flip] = nearest_class(self.classes, batch.velocity[flip])

    def correct(self, outputs: dict[str, torch.Tensor], batch: Batch) -> int:
        predicted = outputs[self.output].argmax(1).cpu().numpy()
        return int((predicted == batch.label).sum())

    def evaluate(self, outputs: dict[str, np.ndarray], label: np.ndarray) -> dict[str, float]:
        if len(label) == 0:
            return {"val_loss": float("nan"), "val_accuracy": float("nan")}
        probs = torch.softmax(torch.from_numpy(outputs[self.output]), dim=1).numpy()
        loss = float(-np.log(np.clip(probs[np.arange(len(label)), label], 1e-12, None)).mean())
        return {"val_loss": loss, "val_accuracy": float((probs.argmax(1) == label).mean())}
