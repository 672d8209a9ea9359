"""The README's BC results table: ``eval-table`` cells at N episodes, resumable cell by cell.

    # one process per checkpoint (one core each), then render the merged table
    python benchmarks/bc_table.py eval --policy.path ROMAN_CKPT --label "ours: ROMAN (BC)" --out DIR &
    python benchmarks/bc_table.py eval --policy.path MONO_CKPT --label "ours: monolithic (BC)" --out DIR &
    wait; python benchmarks/bc_table.py render --out DIR

``eval`` runs :func:`lerobot_roman.training.eval_table.evaluate` (the code behind ``lerobot-roman eval-table``)
one task at a time, scenarios S1..S7 first, then the seven skills, and keeps each task's result in
``DIR/parts/<label>/<task>.json``; a killed run continues with the first missing task. ``carry`` files the cells of
an ``eval-table`` run (its ``eval_table.json``, or another table's part) as parts of a row, so a row can take cells
measured by ``eval-table`` or in another table (byte-identical networks) without running them again::

    python benchmarks/bc_table.py carry --eval-table RUN/eval_table.json --label "ours: ROMAN (BC)" --out DIR

``render`` merges the parts into ``DIR/eval_table.md`` / ``.json`` in the paper's layout (with the paper's rows).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from lerobot_roman import spec
from lerobot_roman.pipeline.persistence import atomic_write
from lerobot_roman.training.eval_table import evaluate, write_table

ORDER = [*spec.SCENARIOS, *spec.SKILLS]


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", label).strip("_")


def parts_dir(out: Path, label: str, noise_cm: float) -> Path:
    """A row's cells: one folder per label and noise level (the paper's 0.5 cm keeps the plain label's name)."""
    return out / "parts" / (_slug(label) + ("" if noise_cm == 0.5 else f"_sigma{noise_cm:g}cm"))


def cmd_eval(args) -> None:
    parts = parts_dir(args.out, args.label, args.noise_cm)
    parts.mkdir(parents=True, exist_ok=True)
    (parts / "label.txt").write_text(args.label + "\n")
    for task in [t for t in ORDER if t in args.tasks]:
        path = parts / f"{task}.json"
        if path.is_file():
            print(f"[bc_table] {args.label} {task}: done already", flush=True)
            continue
        r = evaluate(args.policy_path, [task], args.episodes, args.noise_cm, 1, args.seed, label=args.label,
                     envs_per_worker=args.envs_per_worker, sample_actions=args.sample_actions,
                     sample_gating=args.sample_gating)  # fmt: skip
        atomic_write(path, json.dumps(r, indent=2) + "\n")
        c = r["cells"][0]
        print(f"[bc_table] {args.label} {task}: {c['successes']}/{c['episodes']} in {r['wall_s']:.0f} s", flush=True)


def cmd_carry(args) -> None:
    """Each cell of an eval-table run as a part of ``--label``'s row at the cell's level (a cell already there is
    replaced). The run's wall time and environment steps are shared among its cells by their episodes' steps."""
    try:
        run = json.loads(args.eval_table.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise SystemExit(f"bc_table carry: cannot read {args.eval_table} as JSON ({e}); pass an eval-table run's "
                         f"eval_table.json") from None
    results = None if not isinstance(run, dict) else [run] if "cells" in run else run.get("results")
    if not results:
        raise SystemExit(f"bc_table carry: {args.eval_table} holds no eval-table results (an eval-table run's "
                         f"eval_table.json has a 'results' list, a table's part one row's 'cells')")
    if args.from_label is None and len(results) > 1:
        raise SystemExit(f"bc_table carry: {args.eval_table} has {len(results)} rows; name one with --from-label "
                         f"({', '.join(repr(r['label']) for r in results)})")
    r = results[0] if args.from_label is None else next((x for x in results if x["label"] == args.from_label), None)
    if r is None:
        raise SystemExit(f"bc_table carry: no row {args.from_label!r} in {args.eval_table}")
    steps = {c["task"]: c["mean_steps"] * c["episodes"] for c in r["cells"]}
    total = sum(steps.values()) or 1.0
    for c in r["cells"]:
        if args.noise_cm is not None and c["noise_cm"] != args.noise_cm:
            continue
        parts = parts_dir(args.out, args.label, c["noise_cm"])
        parts.mkdir(parents=True, exist_ok=True)
        (parts / "label.txt").write_text(args.label + "\n")
        part = {**r, "label": args.label, "noise_cm": [c["noise_cm"]], "tasks": [c["task"]], "cells": [c],
                "wall_s": round(r["wall_s"] * steps[c["task"]] / total, 2),
                "env_steps": int(round(r["env_steps"] * steps[c["task"]] / total))}
        part.pop("journal_episodes", None)
        atomic_write(parts / f"{c['task']}.json", json.dumps(part, indent=2) + "\n")
        print(f"[bc_table] {args.label} {c['task']}: {c['successes']}/{c['episodes']} carried from "
              f"{args.eval_table}", flush=True)


def cmd_render(args) -> None:
    results = []
    for parts in sorted((args.out / "parts").iterdir()):
        files = [parts / f"{t}.json" for t in ORDER if (parts / f"{t}.json").is_file()]
        if not files:
            continue
        rs = [json.loads(f.read_text()) for f in files]
        merged = dict(rs[0])
        merged["tasks"] = [t for r in rs for t in r["tasks"]]
        merged["cells"] = [c for r in rs for c in r["cells"]]
        paths = list(dict.fromkeys(r["policy_path"] for r in rs))  # (one per cell when the cells' checkpoints differ)
        merged["policy_path"] = paths[0] if len(paths) == 1 else "`, `".join(paths)
        merged["wall_s"] = round(sum(r["wall_s"] for r in rs), 1)
        merged["episodes"] = max(r["episodes"] for r in rs)  # (cells may differ: each row names its own N)
        merged["env_steps"] = sum(r["env_steps"] for r in rs)
        results.append(merged)
    order = {"moe": 0, "monolithic": 1}
    results.sort(key=lambda r: order.get(r["variant"], 2))
    command = " ; ".join(args.command) if args.command else "python benchmarks/bc_table.py " + " ".join(sys.argv[1:])
    paths = write_table(results, args.out, command)
    print(paths["md"].read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("eval")
    e.add_argument("--policy.path", dest="policy_path", required=True)
    e.add_argument("--label", required=True)
    e.add_argument("--out", type=Path, required=True)
    e.add_argument("--episodes", type=int, default=100)
    e.add_argument("--noise-cm", type=float, default=0.5)
    e.add_argument("--seed", type=int, default=100_000)
    e.add_argument("--envs-per-worker", type=int, default=8)
    e.add_argument("--tasks", nargs="+", default=ORDER, choices=ORDER)
    e.add_argument("--sample-actions", action="store_true", help="eval-table --sample-actions")
    e.add_argument("--sample-gating", action="store_true", help="eval-table --sample-gating")
    c = sub.add_parser("carry")
    c.add_argument("--eval-table", type=Path, required=True,
                   help="an eval-table run's eval_table.json, or another table's part (DIR/parts/<label>/<task>.json)")
    c.add_argument("--label", required=True, help="the row the cells join")
    c.add_argument("--from-label", default=None, help="the run's row to take (when it has several)")
    c.add_argument("--noise-cm", type=float, default=None,
                   help="only the cells at this level (default: every level, each in its own parts folder)")
    c.add_argument("--out", type=Path, required=True)
    r = sub.add_parser("render")
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--command", action="append", default=[], help="the commands that produced the parts")
    args = parser.parse_args()
    {"eval": cmd_eval, "carry": cmd_carry, "render": cmd_render}[args.cmd](args)


if __name__ == "__main__":
    main()
