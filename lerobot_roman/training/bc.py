"""``lerobot-roman train-bc``: behavioural cloning of ROMAN's experts and gating network, via ``lerobot-train``.

The paper trains each network separately: the seven experts on their own demonstrations, then the
Manipulation Network (gating) on the scenario demonstrations with the experts frozen. This command is a thin
wrapper that runs exactly that as a sequence of plain ``lerobot-train`` runs (each command is printed, so any
step can be re-run or resumed by hand):

1. ``DEMOS/<skill>`` for each skill (in :data:`spec.SKILLS` order): the first run from scratch, each next one with
   ``--policy.init_from=<previous run's pretrained_model>`` (every network is copied, only ``<skill>`` trains);
2. ``DEMOS/gating`` with ``--policy.init_from=<last expert run>``: only the gating network trains.

The last run's ``checkpoints/last/pretrained_model`` therefore holds all seven experts plus the MN.

``--variant monolithic`` trains the paper's baseline, one network on every skill's demonstrations (N = 7 x 20 = 140
in the paper). ``lerobot-train`` reads one dataset, so the skill datasets are first merged into
``OUTPUT/monolithic_dataset`` with ``lerobot.datasets.dataset_tools.merge_datasets`` (or pass ``--dataset DIR``).

Layout of ``OUTPUT``: ``NN_<network>/`` per run (lerobot-train's output_dir), ``monolithic_dataset/`` if merged.
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys
from pathlib import Path

from lerobot_roman import spec

LEROBOT_TRAIN = [sys.executable, "-m", "lerobot.scripts.lerobot_train"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--demos", type=Path, required=True,
                        help="folder holding one LeRobotDataset per skill (DEMOS/<skill>) and DEMOS/gating "
                             "(from `lerobot-roman demos`)")
    parser.add_argument("--output", type=Path, required=True, help="folder for the runs (must not hold them yet)")
    parser.add_argument("--variant", choices=("moe", "monolithic"), default="moe")
    parser.add_argument("--skills", nargs="+", choices=spec.SKILLS, default=list(spec.SKILLS),
                        help="skills to train (default: all seven, in chain order)")
    parser.add_argument("--steps-expert", type=int, default=5000, help="BC steps per expert")
    parser.add_argument("--steps-gating", type=int, default=5000, help="BC steps of the gating network")
    parser.add_argument("--steps-monolithic", type=int, default=20000, help="BC steps of the monolithic network")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--no-gating", action="store_true", help="train the experts only")
    parser.add_argument("--init-from", default=None,
                        help="start the chain from this roman_moe pretrained_model (e.g. to retrain some experts "
                             "or only the gating network: --skills ... / --steps-expert 0)")
    parser.add_argument("--dataset", type=Path, default=None,
                        help="monolithic only: train on this dataset instead of merging the skill datasets")
    parser.add_argument("--device", default="cpu", help="--policy.device of every run (default cpu)")
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--extra", action="append", default=[], metavar="ARG",
                        help="extra lerobot-train argument for every run, e.g. --extra=--policy.optimizer_lr=3e-4")
    parser.add_argument("--dry-run", action="store_true", help="print the commands without running them")


def _base_args(args: argparse.Namespace, dataset: Path, out: Path, steps: int) -> list[str]:
    return [
        "--policy.type=roman_moe",
        f"--dataset.repo_id=local/{dataset.name}",
        f"--dataset.root={dataset}",
        f"--output_dir={out}",
        f"--steps={steps}",
        f"--batch_size={args.batch_size}",
        f"--save_freq={steps}",
        f"--log_freq={max(1, min(200, steps // 10))}",
        f"--seed={args.seed}",
        "--policy.push_to_hub=false",
        "--wandb.enable=false",
        "--num_workers=0",
        f"--policy.device={args.device}",
        "--env_eval_freq=0",
    ]


def _checkpoint(run_dir: Path) -> Path:
    return run_dir / "checkpoints" / "last" / "pretrained_model"


def plan(args: argparse.Namespace) -> list[tuple[str, list[str]]]:
    """The (name, lerobot-train command) of every run, in order. Raises if an input is missing."""
    out = args.output.resolve()
    runs: list[tuple[str, list[str]]] = []
    if args.variant == "monolithic":
        dataset = args.dataset.resolve() if args.dataset else out / "monolithic_dataset"
        cmd = [*LEROBOT_TRAIN, *_base_args(args, dataset, out / "00_monolithic", args.steps_monolithic),
               "--policy.variant=monolithic", *args.extra]
        return [("monolithic", cmd)]
    init = args.init_from
    skills = [s for s in spec.SKILLS if s in args.skills] if args.steps_expert > 0 else []
    for i, skill in enumerate(skills):
        run_dir = out / f"{i:02d}_{skill}"
        cmd = [*LEROBOT_TRAIN, *_base_args(args, args.demos.resolve() / skill, run_dir, args.steps_expert),
               f"--policy.train_target={skill}"]
        if init:
            cmd.append(f"--policy.init_from={init}")
        runs.append((skill, cmd + list(args.extra)))
        init = str(_checkpoint(run_dir))
    if not args.no_gating:
        if args.init_from is None and len(skills) < spec.N_SKILLS:
            raise ValueError(
                f"the gating run needs all {spec.N_SKILLS} trained experts: train every skill in this call, pass "
                f"--init-from=<checkpoint with the others>, or add --no-gating"
            )
        run_dir = out / f"{len(skills):02d}_gating"
        cmd = [*LEROBOT_TRAIN, *_base_args(args, args.demos.resolve() / "gating", run_dir, args.steps_gating),
               "--policy.train_target=gating", f"--policy.init_from={init}", *args.extra]
        runs.append(("gating", cmd))
    return runs


def _dataset_of(cmd: list[str]) -> Path:
    return Path(next(a for a in cmd if a.startswith("--dataset.root=")).split("=", 1)[1])


def _output_of(cmd: list[str]) -> Path:
    return Path(next(a for a in cmd if a.startswith("--output_dir=")).split("=", 1)[1])


def _merge_skill_datasets(args: argparse.Namespace, target: Path) -> None:
    from lerobot.datasets.dataset_tools import merge_datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    roots = [args.demos.resolve() / s for s in spec.SKILLS if s in args.skills]
    print(f"merging {len(roots)} skill datasets into {target}", flush=True)
    datasets = [LeRobotDataset(f"local/{r.name}", root=r) for r in roots]
    merge_datasets(datasets, output_repo_id=f"local/{target.name}", output_dir=target)


def run(args: argparse.Namespace) -> int:
    runs = plan(args)
    merge = args.variant == "monolithic" and args.dataset is None
    for name, cmd in runs:
        dataset, out = _dataset_of(cmd), _output_of(cmd)
        if not (merge and name == "monolithic") and not (dataset / "meta" / "info.json").is_file():
            raise FileNotFoundError(
                f"no LeRobotDataset for {name!r} at {dataset}; generate it with `lerobot-roman demos` "
                f"(skill datasets in DEMOS/<skill>, the gating dataset in DEMOS/gating)"
            )
        if out.exists() and not args.dry_run:
            raise FileExistsError(f"{out} already exists; choose another --output (lerobot-train never overwrites)")
    if merge:
        missing = [s for s in args.skills if not (args.demos / s / "meta" / "info.json").is_file()]
        if missing:
            raise FileNotFoundError(f"skill datasets missing under {args.demos}: {missing} (see `lerobot-roman demos`)")
        target = _dataset_of(runs[0][1])
        if args.dry_run:
            print(f"# would merge {args.skills} from {args.demos} into {target}")
        else:
            _merge_skill_datasets(args, target)
    for i, (name, cmd) in enumerate(runs, 1):
        print(f"[train-bc {i}/{len(runs)}] {name}:\n  {shlex.join(cmd)}", flush=True)
        if args.dry_run:
            continue
        rc = subprocess.run(cmd, check=False).returncode
        if rc != 0:
            print(f"train-bc: lerobot-train for {name!r} failed (exit {rc}); the command is above", file=sys.stderr)
            return rc
    final = _checkpoint(_output_of(runs[-1][1]))
    what = "the monolithic network" if args.variant == "monolithic" else f"networks {[n for n, _ in runs]}"
    print(f"train-bc: final checkpoint ({what}{' + earlier ones from --init-from' if args.init_from else ''}):\n"
          f"  {final}")
    return 0
