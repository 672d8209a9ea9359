"""``lerobot-roman check``: run the oracle demonstrator on a task and report success statistics.

The last line printed is one JSON object: ``task``, ``episodes``, ``seed``, ``noise_cm``, ``dart_sigma``,
``success_rate``,
``successes``, ``mean_steps``, ``env_steps_per_s``, ``wall_s``.
"""

from __future__ import annotations

import argparse
import json
import time


def add_arguments(p: argparse.ArgumentParser) -> None:
    from lerobot_roman.spec import valid_task_names

    p.add_argument("--task", default="S7", help=f"skill, scenario or chain: {', '.join(valid_task_names())}")
    p.add_argument("--episodes", type=int, default=10, help="number of seeded episodes (seeds seed..seed+N-1)")
    p.add_argument("--seed", type=int, default=0, help="first episode seed")
    p.add_argument("--noise-cm", type=float, default=0.0,
                   help="observation noise level in cm, the paper's model (0-2.5 in the paper)")
    p.add_argument("--dart-sigma", type=float, default=0.0,
                   help="execute the oracle's actions with DART noise of this scale (as `demos --dart-sigma`; 0: off)")
    p.add_argument("--quiet", action="store_true", help="print only the final JSON line")


def check(task: str, episodes: int, seed: int = 0, noise_cm: float = 0.0, progress: bool = True,
          dart_sigma: float = 0.0) -> dict:
    from lerobot_roman.env import make_env
    from lerobot_roman.env.oracle import play_episode
    from lerobot_roman.spec import resolve_task

    if episodes <= 0:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    if not 0 <= dart_sigma <= 1:
        raise ValueError(f"--dart-sigma must be in [0, 1] (action units; 0 = off), got {dart_sigma}")
    task = resolve_task(task).name
    env = make_env(task, noise_cm=noise_cm)
    results = []
    t0 = time.perf_counter()
    it = range(seed, seed + episodes)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=f"check {task} σ={noise_cm}cm", unit="ep")
    for s in it:
        results.append(play_episode(env, s, dart_sigma=dart_sigma))
        if progress:
            it.set_postfix(success=f"{sum(r['success'] for r in results) / len(results):.3f}")
    wall = time.perf_counter() - t0
    env.close()
    steps = sum(r["steps"] for r in results)
    succ = sum(r["success"] for r in results)
    return {
        "task": task,
        "episodes": episodes,
        "seed": seed,
        "noise_cm": noise_cm,
        "dart_sigma": dart_sigma,
        "success_rate": succ / episodes,
        "successes": succ,
        "failed_seeds": [seed + i for i, r in enumerate(results) if not r["success"]],
        "mean_steps": steps / episodes,
        "env_steps_per_s": steps / wall,
        "wall_s": wall,
    }


def run(args) -> int:
    out = check(args.task, args.episodes, args.seed, args.noise_cm, progress=not args.quiet,
                dart_sigma=args.dart_sigma)
    print(json.dumps(out))
    return 0
