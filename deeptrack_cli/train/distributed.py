"""Data-parallel training under torchrun: the process group, each rank's shard, rank 0's files.

``torchrun --nproc-per-node N -m deeptrack_cli train ...`` starts N processes with RANK,
LOCAL_RANK and WORLD_SIZE set. Each trains a DistributedDataParallel copy of the network on
its shard of every epoch's seeded order (a DistributedSampler over that order) at
``--batch-size / N`` pairs a step, so the global batch stays ``--batch-size``; the gradients
are averaged at every step (gloo on the CPU, nccl on CUDA). Rank 0 alone writes the run
folder. Without torchrun (WORLD_SIZE unset or 1) every function here is a no-op and the
training is the one-process training, bit for bit.
"""

from __future__ import annotations

import atexit
import math
import os
from pathlib import Path

import numpy as np

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.runs import check_run_folder, open_run_folder


def world_size() -> int:
    return int(os.environ.get("WORLD_SIZE", "1"))


def rank() -> int:
    return int(os.environ.get("RANK", "0"))


def is_main() -> bool:
    """True in the one process that writes files and prints (rank 0, or the only process)."""
    return rank() == 0


def is_distributed() -> bool:
    return world_size() > 1


def process_group() -> str | None:
    """The collective backend a distributed run uses: nccl where CUDA is, gloo on the CPU."""
    if not is_distributed():
        return None
    import torch

    return "nccl" if torch.cuda.is_available() else "gloo"


def start() -> None:
    """Join the process group of this torchrun run (once; left when the process exits)."""
    import torch
    import torch.distributed as dist

    if dist.is_initialized():
        return
    if torch.cuda.is_available():
        torch.cuda.set_device(int(os.environ.get("LOCAL_RANK", "0")))
    dist.init_process_group(process_group())
    atexit.register(dist.destroy_process_group)


def barrier() -> None:
    if is_distributed():
        import torch.distributed as dist

        dist.barrier()


def check_world(train_groups: int, batch_size: int, unit: str, ranks: int | None = None,
                flag: str = "--nproc-per-node") -> None:
    """Refuse more ranks than training positions (episodes), or a batch the ranks cannot share.

    ``ranks``: the world to check (None: this torchrun run's); ``flag``: the option that sets it.
    """
    ranks = world_size() if ranks is None else ranks
    started = "torchrun started" if flag == "--nproc-per-node" else f"{flag} asks for"
    if ranks > train_groups:
        raise UserInputError(f"{started} {ranks} ranks but there are only {train_groups} training {unit}s; "
                             f"use {flag} {train_groups} or fewer")
    if batch_size % ranks:
        raise UserInputError(f"--batch-size {batch_size} is not divisible by the {ranks} ranks; use a multiple "
                             f"of {ranks}, e.g. {max(ranks, batch_size - batch_size % ranks)}")


def open_shared_run_folder(out: str | Path, resume: bool) -> Path:
    """The run folder: checked by every rank before rank 0 alone creates it.

    The ranks join their process group here, after the checks of the data and the world size,
    and check the folder before any writes, so bad input is refused by all of them alike.
    """
    if not is_distributed():
        return open_run_folder(out, resume)
    start()
    check_run_folder(out, resume)
    barrier()
    folder = open_run_folder(out, resume) if is_main() else Path(out)
    barrier()
    return folder


def threads_per_rank(threads: int) -> int:
    """``--threads`` 0 under torchrun: this machine's cores shared out among its ranks."""
    if threads or not is_distributed():
        return threads
    local = int(os.environ.get("LOCAL_WORLD_SIZE", str(world_size())))
    return max(1, (os.cpu_count() or 1) // local)


def rank_batch(batch_size: int) -> int:
    return batch_size // world_size()


def rank_count(count: int) -> int:
    """Pairs a rank trains per epoch: the padded share the sampler gives every rank."""
    return math.ceil(count / world_size())


def shard(order: np.ndarray) -> np.ndarray:
    """This rank's part of an epoch's order, as a DistributedSampler deals it (padded to equal parts)."""
    if not is_distributed():
        return order
    from torch.utils.data import DistributedSampler

    sampler = DistributedSampler(order, num_replicas=world_size(), rank=rank(), shuffle=False, drop_last=False)
    return order[np.fromiter(iter(sampler), dtype=np.int64)]


def wrap(model):
    """The network as it trains: a DistributedDataParallel copy under torchrun, else itself."""
    if not is_distributed():
        return model
    from torch.nn.parallel import DistributedDataParallel

    return DistributedDataParallel(model)


def sum_over_ranks(*values: float) -> tuple[float, ...]:
    """Every rank's values added up (an epoch's loss sum, correct and seen counts)."""
    if not is_distributed():
        return values
    import torch
    import torch.distributed as dist

    device = torch.device("cuda") if process_group() == "nccl" else torch.device("cpu")
    tensor = torch.tensor(values, dtype=torch.float64, device=device)
    dist.all_reduce(tensor)
    return tuple(float(v) for v in tensor.cpu())
