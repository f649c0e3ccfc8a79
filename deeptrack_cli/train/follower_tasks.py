"""The regression heads as training tasks: target pose, target velocity, visibility, free range.

The follower trains all three on a continuous dataset; a stop-and-go dataset can train the velocity
head alone or beside the paper's class head (``--heads``).

Regression targets are divided by the network's scales (model/network.py), so each loss is
of order one; the pose is learned only where the target is in the second frame, the
velocity only where it is in both. Each task's weight comes from the train config.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.model.network import (
    FREE_RANGE,
    FREE_RANGE_SCALE,
    POSE,
    POSE_SCALE,
    VELOCITY,
    VELOCITY_SCALE,
    VISIBLE_LOGIT,
)
from deeptrack_cli.train.task import Batch, Task


def _masked_smooth_l1(prediction: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    if not bool(mask.any()):
        return prediction.sum() * 0.0
    return nn.functional.smooth_l1_loss(prediction[mask], target[mask], beta=0.1)


class VisibleTask(Task):
    output = VISIBLE_LOGIT

    def __init__(self, weight: float):
        self.weight = weight

    def targets(self, batch: Batch, device: torch.device) -> torch.Tensor:
        return torch.from_numpy(batch.visible.astype(np.float32)).to(device)

    def loss(self, outputs, targets):
        return self.weight * nn.functional.binary_cross_entropy_with_logits(outputs[self.output].float(), targets)

    def correct(self, outputs, batch: Batch) -> int:
        return int(((outputs[self.output] > 0).cpu().numpy() == batch.visible).sum())

    def evaluate(self, outputs: dict[str, np.ndarray], truth: dict[str, np.ndarray]) -> dict[str, float]:
        return {"val_visible_accuracy": float(((outputs[self.output] > 0) == truth["visible"]).mean())}


class _Regression(Task):
    scale: tuple[float, ...]
    field: str

    def __init__(self, weight: float):
        self.weight = weight

    def mask(self, batch: Batch) -> np.ndarray:
        raise NotImplementedError

    def targets(self, batch: Batch, device: torch.device) -> torch.Tensor:
        scaled = getattr(batch, self.field) / np.asarray(self.scale, dtype=np.float32)
        return torch.from_numpy(np.concatenate([scaled, self.mask(batch)[:, None]], axis=1).astype(np.float32)
                                ).to(device)

    def loss(self, outputs, targets):
        mask = targets[:, -1] > 0.5
        return self.weight * _masked_smooth_l1(outputs[self.output].float(), targets[:, :-1], mask)

    def correct(self, outputs, batch: Batch) -> int:
        return 0

    def answer(self, outputs: dict[str, np.ndarray]) -> np.ndarray:
        """The head's answer in physical units."""
        return outputs[self.output] * np.asarray(self.scale, dtype=np.float32)


class PoseTask(_Regression):
    output, field, scale = POSE, "pose", POSE_SCALE

    def mask(self, batch: Batch) -> np.ndarray:
        return batch.visible

    def evaluate(self, outputs, truth) -> dict[str, float]:
        keep = truth["visible"]
        if not keep.any():
            return {"val_distance_mae_m": math.nan, "val_bearing_mae_deg": math.nan, "val_heading_mae_deg": math.nan}
        error = np.abs(self.answer(outputs)[keep] - truth["pose"][keep])
        return {"val_distance_mae_m": float(error[:, 0].mean()),
                "val_bearing_mae_deg": float(np.degrees(error[:, 1].mean())),
                "val_heading_mae_deg": float(np.degrees(error[:, 2].mean()))}


class VelocityTask(_Regression):
    """The target's [v, w]; on a stop-and-go dataset (no visibility per frame) every pair counts.

    ``mirror_batch`` has negated w in the velocity already; with a class table the mirrored
    pairs' labels become the nearest class of that velocity, as the class head's do, so the
    running accuracy of a velocity-only network is scored against the mirrored pair's class.
    """

    output, field, scale = VELOCITY, "velocity", VELOCITY_SCALE

    def __init__(self, weight: float, classes: np.ndarray | None = None):
        super().__init__(weight)
        self.classes = classes  # with a class table, the running accuracy is that of the nearest class

    def mask(self, batch: Batch) -> np.ndarray:
        if batch.visible is None:
            return np.ones(len(batch.velocity), dtype=bool)
        return batch.visible & batch.visible_first

    def mirror(self, batch: Batch, flip: np.ndarray) -> None:
        if self.classes is not None:
            batch.label[flip] = nearest_class(self.classes, batch.velocity[flip])

    def correct(self, outputs, batch: Batch) -> int:
        if self.classes is None:
            return 0
        answer = outputs[self.output].float().detach().cpu().numpy() * np.asarray(self.scale, dtype=np.float32)
        return int((nearest_class(self.classes, answer) == batch.label).sum())

    def evaluate(self, outputs, truth) -> dict[str, float]:
        keep = truth["visible"] & truth["visible_first"]
        if not keep.any():
            return {"val_v_rmse": math.nan, "val_w_rmse": math.nan}
        error = self.answer(outputs)[keep] - truth["velocity"][keep]
        return {"val_v_rmse": float(np.sqrt((error[:, 0] ** 2).mean())),
                "val_w_rmse": float(np.sqrt((error[:, 1] ** 2).mean()))}


class FreeRangeTask(Task):
    """How far the floor is free in each bin of the second frame's view (envs/free_range.py).

    Learned on a drawn world's pairs only (the empty world's files have no truth of it); the
    mirror reverses the bins. The figure: the mean error in m over bins, and over the bins
    nearer than 1.5 m, where the follower turns away.
    """

    output = FREE_RANGE
    NEAR = 1.5  # m

    def __init__(self, weight: float):
        self.weight = weight

    def targets(self, batch: Batch, device: torch.device) -> torch.Tensor:
        ranges = batch.free_range if batch.free_range is not None else np.full((len(batch.label), 1), np.nan)
        return torch.from_numpy((ranges / FREE_RANGE_SCALE).astype(np.float32)).to(device)

    def loss(self, outputs, targets):
        known = torch.isfinite(targets).all(dim=1)
        prediction = outputs[self.output].float()
        if not bool(known.any()):
            return prediction.sum() * 0.0
        return self.weight * nn.functional.smooth_l1_loss(prediction[known], targets[known], beta=0.1)

    def mirror(self, batch: Batch, flip: np.ndarray) -> None:
        if batch.free_range is not None:
            batch.free_range = batch.free_range.copy()
            batch.free_range[flip] = batch.free_range[flip, ::-1]

    def correct(self, outputs, batch: Batch) -> int:
        return 0

    def evaluate(self, outputs, truth) -> dict[str, float]:
        ranges = truth.get("free_range")
        known = np.zeros(0, bool) if ranges is None else np.isfinite(ranges).all(axis=1)
        if not known.any():
            return {"val_free_range_mae_m": math.nan, "val_free_range_near_mae_m": math.nan}
        answer = outputs[self.output][known] * FREE_RANGE_SCALE
        error = np.abs(answer - ranges[known])
        near = ranges[known] < self.NEAR
        return {"val_free_range_mae_m": float(error.mean()),
                "val_free_range_near_mae_m": float(error[near].mean()) if near.any() else math.nan}
