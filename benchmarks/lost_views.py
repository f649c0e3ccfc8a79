"""The follower's view before each lost or misled episode of a continuous `track` run, replayed.

Each lost or misled episode of each policy (at most --max a policy) is played again with its frames drawn,
and RUN/views/POLICY_NNNN.png shows the follower's view 3, 2 and 1 s before the loss (or the mislead, for a
misled episode) and at it, beside the top-down pictures in RUN/losses/. A replay is checked against the run:
each line says whether it found the same lost reason, loss time and mislead as track.json.

    python benchmarks/lost_views.py runs/track_ambiguous --policies expert,visual-servo --max 4
"""

from __future__ import annotations

import argparse
import sys

from deeptrack_cli.errors import UserInputError, one_line
from deeptrack_cli.track.replay import draw_views, episodes_to_draw, open_track_run, outcome


def listed(text: str) -> list[str]:
    return [item.strip() for item in text.split(",") if item.strip()]


def episode_list(text: str) -> list[int]:
    try:
        return [int(item) for item in listed(text)]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of episode numbers") from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="the --out folder of a finished `deeptrack track --mode continuous` run")
    parser.add_argument("--policies", type=listed, default=None, help="comma-separated (default: all the run's)")
    parser.add_argument("--episodes", type=episode_list, default=None, help="comma-separated (default: all)")
    parser.add_argument("--max", type=int, default=6, help="pictures a policy at most (default 6)")
    args = parser.parse_args(argv)
    try:
        run = open_track_run(args.run)
        picked = episodes_to_draw(run, args.policies, args.episodes, args.max)
        for policy, indices in picked.items():
            if not indices:
                print(f"{policy}: no lost or misled episode to show")
            for index in indices:
                views = draw_views(run, policy, index)
                said = "the replay matches the run" if views.matched else \
                    f"THE REPLAY DIFFERS: {outcome(views.replayed)}, the run {outcome(views.stored)}"
                print(f"{views.path}: {policy} episode {index}, {outcome(views.stored)}, shown at the "
                      f"{views.moment} ({views.moment_s:.1f} s); {said}")
    except UserInputError as err:
        print(f"Error: {one_line(err)}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
