"""Several continuous datasets as one (DAgger aggregates every round's episodes with the first).

Episodes are copied in order (compressed chunks as they are) and numbered on; the root keeps
the first file's camera and config, with the episode count of the whole, and names every
source with its fingerprint in ``aggregated_from``.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.data.episodes.layout import EPISODES_GROUP, episode_name, episodes_fingerprint
from deeptrack_cli.data.episodes.reader import open_episodes
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import atomic_hdf5


def aggregate_episodes(sources: list[str | Path], out: str | Path) -> Path:
    names = []
    with atomic_hdf5(out) as tmp, h5py.File(tmp, "w") as dst:
        group = dst.create_group(EPISODES_GROUP)
        for k, source in enumerate(sources):
            with open_episodes(source) as src:
                if k == 0:
                    for key, value in src.attrs.items():
                        dst.attrs[key] = value
                elif not np.array_equal(src.attrs["image_size"], dst.attrs["image_size"]) or \
                        int(src.attrs["camera_hz"]) != int(dst.attrs["camera_hz"]):
                    raise UserInputError(f"{source} has another camera than {sources[0]}; "
                                         "aggregate only datasets of one camera")
                names.append({"path": str(source), "fingerprint": episodes_fingerprint(src),
                              "episodes": len(src[EPISODES_GROUP])})
                for name in sorted(src[EPISODES_GROUP]):
                    src.copy(src[EPISODES_GROUP][name], group, name=episode_name(len(group)))
        config = json.loads(dst.attrs["config"])
        config["continuous"]["episodes"] = len(group)
        dst.attrs["config"] = json.dumps(config)
        dst.attrs["aggregated_from"] = json.dumps(names)
    return Path(out)
