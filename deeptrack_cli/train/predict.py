"""Running a network over pairs in memory."""

from __future__ import annotations

import numpy as np
import torch

from deeptrack_cli.model.network import DeepTrackNet
from deeptrack_cli.train.device import Runtime, to_input
from deeptrack_cli.train.pairs import PairSet


@torch.no_grad()
def predict(model: DeepTrackNet, pairs: PairSet, runtime: Runtime, batch_size: int = 64) -> np.ndarray:
    """Class probabilities (N, K), in pair order."""
    model.eval()
    out = []
    for start in range(0, len(pairs), batch_size):
        sl = slice(start, start + batch_size)
        with runtime.autocast():
            logits = model(to_input(pairs.image1[sl], runtime), to_input(pairs.image2[sl], runtime))
        out.append(torch.softmax(logits.float(), dim=1).cpu().numpy())
    return np.concatenate(out) if out else np.zeros((0, model.config.num_classes), np.float32)
