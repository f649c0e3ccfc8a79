"""Every robot a frame shows, as rows of one table: the labels of a detector, in both dataset kinds.

A continuous episode and a pair position keep the same table: per frame how many robots it
shows (a counts dataset) and one row per robot seen, frame after frame (a labels dataset), with
the columns ``ROBOT_COLUMNS``. The rows come from the truth's sightings (``perception/truth.py``)
and the visible share (``sim/silhouette.py``); this module writes, checks and summarises them.
It does not import the simulator, so `info` reads labels without loading PyBullet.
"""

from __future__ import annotations

from collections.abc import Sequence

import h5py
import numpy as np

from deeptrack_cli.perception.record import Sighting

# identity 0 is the target, 1.. the distractors; the box in px; the place in m; heading rad; (v m/s, w rad/s);
# visible_share: its pixels over those it would show with nothing in front of it (sim/silhouette.py)
ROBOT_COLUMNS = ("identity", "box_x", "box_y", "box_width", "box_height", "pixels", "forward", "left", "heading",
                 "v", "w", "visible_share")
PARTLY_HIDDEN = 0.9  # a robot showing less than this share of itself counts as partly hidden in `info`
NO_LABELS = "none (recorded before every robot seen was kept; collect again for a detector's labels)"


def label_row(robot: Sighting, share: float) -> tuple:
    """One robot seen in a frame as a row of ROBOT_COLUMNS (the truth's sightings give every field but the share)."""
    return (robot.identity, *robot.box, robot.pixels, robot.forward, robot.left, robot.heading, *robot.velocity,
            share)


def write_labels(group: h5py.Group, labels_name: str, counts_name: str, frames: Sequence[Sequence[tuple]]) -> None:
    """The rows of every frame (``frames``: one list of ``label_row`` rows a frame) as the labels and counts
    datasets ``labels_name`` (sum of the counts, len(ROBOT_COLUMNS)) float32 and ``counts_name`` (frames,) int32."""
    rows = [row for frame in frames for row in frame]
    group.create_dataset(labels_name, data=np.asarray(rows, dtype=np.float32).reshape(-1, len(ROBOT_COLUMNS)))
    group.create_dataset(counts_name, data=np.array([len(frame) for frame in frames], dtype=np.int32))


def has_labels(group: h5py.Group, labels_name: str, counts_name: str) -> bool:
    return labels_name in group and counts_name in group


def label_problems(where: str, group: h5py.Group, labels_name: str, counts_name: str, frames: int) -> list[str]:
    """One table of a group (``where``: 'episode 0003', 'position 01'), where it keeps one: a count per frame,
    and as many rows as the counts say; none for a group recorded before the labels were kept."""
    if labels_name not in group and counts_name not in group:
        return []
    if not has_labels(group, labels_name, counts_name):
        return [f"{where}: one of '{labels_name}' and '{counts_name}' without the other"]
    counts, rows = group[counts_name], group[labels_name]
    if counts.shape != (frames,):
        return [f"{where}: '{counts_name}' has shape {counts.shape}, not ({frames},)"]
    total = int(np.sum(counts[()]))
    if rows.ndim != 2 or rows.shape[1] != len(ROBOT_COLUMNS) or rows.shape[0] != total:
        return [f"{where}: '{labels_name}' has shape {rows.shape}, not ({total}, {len(ROBOT_COLUMNS)}) as "
                f"'{counts_name}' says"]
    return []


def label_summary(rows: np.ndarray, counts: np.ndarray) -> dict[str, float]:
    """How many robots ``rows`` (R, len(ROBOT_COLUMNS)) hold over the frames ``counts`` (F,) counts: sightings, of
    the target and of distractors, those partly hidden, and the share of frames that show the target and that
    show a distractor. The columns are those ``label_problems`` checked."""
    frames = len(counts)
    frame_of = np.repeat(np.arange(frames), counts)  # the frame of each row
    target = rows[:, ROBOT_COLUMNS.index("identity")] == 0
    share = rows[:, ROBOT_COLUMNS.index("visible_share")]
    return {"frames": frames, "sightings": len(rows), "target": int(target.sum()),
            "partly_hidden": int((share < PARTLY_HIDDEN).sum()), "distractors": int((~target).sum()),
            "frames_with_target": len(np.unique(frame_of[target])) / max(frames, 1),
            "frames_with_distractor": len(np.unique(frame_of[~target])) / max(frames, 1)}


def labels_line(labels: dict | None) -> str:
    """The `info` line of a ``label_summary`` (None: the file keeps no labels)."""
    if labels is None:
        return NO_LABELS
    return (f"{labels['sightings']} robots seen in {labels['frames']} frames: the target {labels['target']} "
            f"({100 * labels['frames_with_target']:.1f} % of frames), distractors {labels['distractors']} "
            f"({100 * labels['frames_with_distractor']:.1f} % of frames); {labels['partly_hidden']} partly hidden "
            f"(showing under {PARTLY_HIDDEN:.0%} of themselves)")
