"""How a stage-2 run decides when to stop and which checkpoint it hands on, from its periodic evaluations.

A run evaluates its starting checkpoint (step 0: the BC network it fine-tunes) and every checkpoint after it
(``OUTPUT/evals.jsonl``). :func:`plateaued` is the stopping rule: the run stops once ``patience`` evaluations in a
row have not beaten the best one before them. :func:`select` picks the checkpoint the run hands on: the best
evaluation, the earliest of equals, so a run that never beats its start hands on the BC network unchanged.
"""

from __future__ import annotations

import json
from pathlib import Path

SELECTED_FILE = "selected.json"


def read_evals(path: Path) -> list[dict]:
    """The evaluations of ``evals.jsonl`` in step order, one per step (a resumed run may have written a step
    twice: the later line wins)."""
    if not Path(path).is_file():
        return []
    by_step = {}
    for line in Path(path).read_text().splitlines():
        if line.strip():
            e = json.loads(line)
            by_step[int(e["step"])] = e
    return [by_step[s] for s in sorted(by_step)]


def plateaued(successes: list[float], patience: int, min_delta: float = 0.0) -> bool:
    """Whether the last ``patience`` values of ``successes`` (evaluations in order) all fail to beat the best value
    before them by more than ``min_delta``. ``patience`` <= 0 never stops."""
    if patience <= 0 or len(successes) <= patience:
        return False
    best_before = max(successes[:-patience])
    return max(successes[-patience:]) <= best_before + min_delta


def select(evals: list[dict]) -> dict | None:
    """The evaluation of the checkpoint to hand on: the highest success rate, then the highest mean return, then the
    earliest step; None without evaluations."""
    if not evals:
        return None
    return min(evals, key=lambda e: (-e["success_rate"], -e.get("mean_return", 0.0), e["step"]))
