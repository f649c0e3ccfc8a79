"""How well the tracker keeps identities on a recording's robot labels: IDF1, ID switches, MOTA (motmetrics).

    deeptrack collect --mode continuous --world ambiguous --episodes 10 --seconds 60 --out amb.h5
    python benchmarks/identities.py --data amb.h5 [--json out.json]

Each episode's labels (every robot the camera saw, with its identity: the truth perceiver's record)
are replayed frame by frame through the tracker, driven by the follower's recorded motion, with the
default tracker settings and with the expert's. This is the truth perceiver's figure, the ceiling a
detector's output through the same tracker is measured against (issue 42): what the tracker loses
with perfect sightings is the tracker's, not the perception's. Prints the figures over all episodes
and the target's ID switches per 10 minutes.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.data.episodes.layout import EPISODES_GROUP, ROBOT_COUNTS, ROBOT_LABELS
from deeptrack_cli.data.robot_labels import ROBOT_COLUMNS
from deeptrack_cli.perception.record import TRUTH
from deeptrack_cli.policies.planned import EXPERT_TRACKER
from deeptrack_cli.provenance import git_commit
from deeptrack_cli.tracking.config import TrackerConfig
from deeptrack_cli.tracking.identities import identity_figures, replay, sightings_of_rows
from deeptrack_cli.tracking.tracker import Tracker

SETTINGS = {"default": TrackerConfig(), "expert": EXPERT_TRACKER}


def episode_frames(episode: h5py.Group) -> tuple[np.ndarray, np.ndarray, list[tuple]]:
    counts, rows = episode[ROBOT_COUNTS][()], episode[ROBOT_LABELS][()]
    starts = np.concatenate([[0], np.cumsum(counts)])
    frames = [sightings_of_rows(rows[a:b], TRUTH, ROBOT_COLUMNS) for a, b in zip(starts[:-1], starts[1:], strict=True)]
    return episode["time"][()], episode["follower_pose"][()], frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, required=True, help="a continuous dataset with robot labels")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    with h5py.File(args.data, "r") as handle:
        episodes = [handle[EPISODES_GROUP][name] for name in sorted(handle[EPISODES_GROUP])]
        if not episodes or ROBOT_LABELS not in episodes[0]:
            sys.exit(f"{args.data} keeps no robot labels; collect it again with `deeptrack collect --mode continuous`")
        world = json.loads(handle.attrs["config"]).get("world", {}).get("world", "empty")
        replays = [episode_frames(episode) for episode in episodes]
    seconds = sum(float(times[-1] - times[0]) for times, _, _ in replays)
    results = {}
    for name, config in SETTINGS.items():
        figures = identity_figures([replay(Tracker(config), times, poses, sightings)
                                    for times, poses, sightings in replays])
        results[name] = {**figures.__dict__, "target_switches_per_10_min": figures.per_minutes(seconds)}
        print(f"{name:8s} tracker on the truth's sightings: IDF1 {figures.idf1:.3f}, ID switches "
              f"{figures.id_switches} (the target's {figures.target_switches}, "
              f"{figures.per_minutes(seconds):.2f} per 10 min), MOTA {figures.mota:.3f}, misses {figures.misses}, "
              f"false tracks {figures.false_tracks}")
    print(f"{len(replays)} episodes of world '{world}', {seconds / 60:.1f} min, commit {git_commit()}, "
          f"machine {platform.processor() or platform.machine()}")
    if args.json:
        args.json.write_text(json.dumps({"data": str(args.data), "world": world, "minutes": seconds / 60,
                                         "figures": results, "commit": git_commit()}, indent=2))


if __name__ == "__main__":
    main()
