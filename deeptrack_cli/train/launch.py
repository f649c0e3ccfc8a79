"""`deeptrack train --nproc N`: torchrun started for the user, after the checks every rank makes.

Started by hand, torchrun reports a rank that refused its input in torchrun's own words (a
multi-line report, exit 1). Started from here, the same checks run once in this process before
any rank exists: more ranks than training positions, a batch the ranks cannot share, a run
folder that is there already. Bad input is then one line and exit 2, and nothing is written.
The ranks get the checked config as a file (``--config``), so each trains exactly what was
checked.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.runs import check_run_folder
from deeptrack_cli.train import distributed
from deeptrack_cli.train.kinds import DatasetKind

NPROC_FLAG = "--nproc"


def check_launch(config: TrainConfig, nproc: int, resume: bool, kind: DatasetKind) -> None:
    """Every check a rank would make on ``config`` in a world of ``nproc`` ranks, made here first."""
    if nproc < 1:
        raise UserInputError(f"{NPROC_FLAG} {nproc} is not a number of processes; use 1 or more")
    if distributed.is_distributed():
        raise UserInputError(f"{NPROC_FLAG} starts torchrun itself; under torchrun leave it out "
                             "(torchrun's --nproc-per-node sets the ranks)")
    import torch.distributed as dist

    if nproc > 1 and not dist.is_available():
        raise UserInputError(f"{NPROC_FLAG} {nproc} needs torch.distributed, which this torch build lacks; "
                             f"use {NPROC_FLAG} 1")
    resolved = config.resolved(kind.name)
    with kind.open(resolved.data) as handle:
        train_names, _ = kind.resolve(handle, resolved.train_positions, resolved.val_positions)
        info = kind.info(handle)
        resolved.network_config(len(info.classes), kind.name)  # the network's options
        kind.check_start(resolved, info, resume)  # the preset, --init, a --resume's settings
    distributed.check_world(len(train_names), resolved.batch_size, kind.unit, ranks=nproc, flag=NPROC_FLAG)
    check_run_folder(resolved.out, resume)


def torchrun_command(config_file: Path, nproc: int, resume: bool) -> list[str]:
    """The torchrun line that trains ``config_file``'s config in ``nproc`` ranks on this machine."""
    return [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc-per-node={nproc}",
            "-m", "deeptrack_cli", "train", "--config", str(config_file), *(["--resume"] if resume else [])]


def launch_ranks(config: TrainConfig, nproc: int, resume: bool, kind: DatasetKind) -> int:
    """Check, then train ``config`` data-parallel in ``nproc`` ranks; torchrun's exit code.

    The ranks write the run folder as under a hand-started torchrun (rank 0 alone, the world
    size in its config.json). The config file the ranks read lives in a temporary folder that
    is gone when they finish.
    """
    check_launch(config, nproc, resume, kind)
    with tempfile.TemporaryDirectory(prefix="deeptrack-launch-") as folder:
        config_file = Path(folder) / "train.json"
        config_file.write_text(json.dumps({"train": config.to_dict()}))
        return subprocess.run(torchrun_command(config_file, nproc, resume), check=False).returncode
