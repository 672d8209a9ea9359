"""The demonstration generator's argument checks: skill and scenario lists, counts, root, noise, seed, workers, DART.

Everything here runs before any episode (from :mod:`lerobot_roman.datasets.generate` and from
``lerobot-roman demos``), so a bad argument is refused with a :class:`ValueError` (or a :class:`FileExistsError`
for an existing root) that names the valid values, and nothing is started or written.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lerobot_roman import spec
from lerobot_roman.workers import default_workers


def parse_skills(text: str | Sequence[str]) -> list[str]:
    """``"all"``, one skill name, a comma-separated list, or a list of names → skill names (validated, in order)."""
    items = _split(text)
    if items == ["all"]:
        return list(spec.SKILLS)
    for s in items:
        if s not in spec.SKILL_OBS:
            raise ValueError(f"unknown skill {s!r}; valid skills: {', '.join(spec.SKILLS)} (or 'all')")
    return _no_duplicates(items, "skill")


def parse_scenarios(text: str | Sequence[str]) -> list[str]:
    """``"all"``, ``"S1..S7"`` (a range), ``"S1,S3"`` (a list, ranges allowed inside) or a list → scenario names."""
    items = _split(text)
    if items == ["all"]:
        return list(spec.SCENARIOS)
    valid = (
        f"valid scenarios: {', '.join(spec.SCENARIOS)}, a range such as S1..S7, a list such as S1,S3, or 'all'"
    )
    out: list[str] = []
    for item in items:
        if ".." in item:
            lo, _, hi = item.partition("..")
            lo, hi = lo.strip(), hi.strip()
            names = list(spec.SCENARIOS)
            if lo not in spec.SCENARIOS or hi not in spec.SCENARIOS or names.index(lo) > names.index(hi):
                raise ValueError(f"bad scenario range {item!r}; {valid}")
            out += names[names.index(lo) : names.index(hi) + 1]
        elif item in spec.SCENARIOS:
            out.append(item)
        else:
            raise ValueError(f"unknown scenario {item!r}; {valid}")
    return _no_duplicates(out, "scenario")


def _split(text: str | Sequence[str]) -> list[str]:
    parts = text.split(",") if isinstance(text, str) else list(text)
    items = [str(p).strip() for p in parts if str(p).strip()]
    if not items:
        raise ValueError(f"expected at least one name, got {text!r}")
    return items


def _no_duplicates(items: list[str], what: str) -> list[str]:
    dup = sorted({i for i in items if items.count(i) > 1})
    if dup:
        raise ValueError(f"{what} listed more than once: {', '.join(dup)}")
    return items


def check_count(n, name: str) -> int:
    """``n`` as an ``int`` if it is a positive integer (``name`` is the argument's name in the error)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n <= 0:
        raise ValueError(f"{name} must be a positive integer, got {n!r}")
    return int(n)


def check_retreat(dart_retreat) -> float:
    """``dart_retreat`` as a ``float`` if it is a probability per decision in [0, 1) (0 = no retreats)."""
    if not isinstance(dart_retreat, (int, float)) or not math.isfinite(dart_retreat) or not 0 <= dart_retreat < 1:
        raise ValueError(f"dart_retreat must be in [0, 1) (the chance per decision of a retreat home; 0 = off), got "
                         f"{dart_retreat!r}")
    return float(dart_retreat)


def check_dart(dart_sigma) -> float:
    """``dart_sigma`` as a ``float`` if it is in [0, 1] (action units; 0 = DART off)."""
    if not isinstance(dart_sigma, (int, float)) or not math.isfinite(dart_sigma) or not 0 <= dart_sigma <= 1:
        raise ValueError(f"dart_sigma must be in [0, 1] (action units; 0 = off), got {dart_sigma!r}")
    return float(dart_sigma)


def check_common(root, noise_cm, seed, workers) -> tuple[Path, float, int, int]:
    """``(root, noise_cm, seed, workers)`` checked and normalised; ``workers=None`` becomes
    :func:`lerobot_roman.workers.default_workers`. Raises :class:`FileExistsError` if ``root`` exists."""
    root = Path(root)
    if root.exists() or root.is_symlink():
        raise FileExistsError(f"{root} already exists; pick a new folder (it is left untouched)")
    bad_noise = isinstance(noise_cm, bool) or not isinstance(noise_cm, (int, float))
    if bad_noise or not math.isfinite(noise_cm) or noise_cm < 0:
        raise ValueError(f"noise_cm must be a finite number >= 0 (the paper sweeps 0-2.5 cm), got {noise_cm!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    workers = default_workers() if workers is None else workers  # at most 8: beyond, the one writer is the limit
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    return root, float(noise_cm), int(seed), int(workers)
