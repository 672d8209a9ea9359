"""``lerobot-roman convert-mlagents``: convert a ROMAN ML-Agents 0.15 ``.demo`` file to a LeRobotDataset.

The decoder, the checks and the dataset layout are :mod:`lerobot_roman.datasets.mlagents`'s.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lerobot_roman import spec
from lerobot_roman.commands._argv import command_argv


def argv(**opts) -> list[str]:
    """The ``lerobot-roman convert-mlagents`` command line with ``opts`` (argparse dests, in the order given;
    ``demo`` is the positional ``PATH.demo``). Recorded in every converted dataset's ``meta/roman.json``."""
    return command_argv("convert-mlagents", opts, positional=("demo",))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from lerobot_roman.datasets.mlagents import DEFAULT_FPS

    parser.add_argument("demo", type=Path, metavar="PATH.demo", help="an ML-Agents 0.15 .demo file from ROMAN")
    parser.add_argument(
        "--skill", required=True, metavar="NAME", help=f"the expert recorded in the file: {', '.join(spec.SKILLS)}"
    )
    parser.add_argument(
        "--root", required=True, type=Path, metavar="DIR", help="the dataset folder to create (must not exist)"
    )
    parser.add_argument("--repo-id", default=None, help="dataset repo id (default: lerobot_roman/mlagents_<skill>)")
    parser.add_argument("--fps", type=int, default=DEFAULT_FPS, help=f"frames per second (default {DEFAULT_FPS})")


def run(args: argparse.Namespace) -> int:
    from lerobot_roman.datasets.mlagents import EXPERT_LAYOUTS, convert_file

    root, demo, repo_id = convert_file(args.demo, args.skill, args.root, args.repo_id, args.fps)
    lengths = [ep.length for ep in demo.episodes]
    print(
        f"converted {demo.path.name} ({EXPERT_LAYOUTS[args.skill].expert}, {demo.obs_size} obs): "
        f"{len(demo.episodes)} episodes, {demo.n_frames} frames (lengths {min(lengths)}-{max(lengths)}) "
        f"-> {root} (repo_id {repo_id})"
    )
    return 0
