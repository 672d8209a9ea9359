"""Compare two ``benchmarks/identity.sh`` outputs: what differs beyond paths and wall-clock times.

    python benchmarks/identity_compare.py A B [--out RESULT.md]

A file whose sha256 matches is identical. Otherwise it is compared with its output root (``A``, ``B``) written as
``<OUT>``, and with the fields that hold wall-clock times left out (``seconds``, ``wall_s``, ``steps_per_s``, a
Monitor's episode times ``t``): JSON/JSONL by value, ``hybrid_state.pt`` tensor by tensor, an evaluation table by its
result cells (``eval_table.json``'s ``cells``, ``eval_table.md``'s table rows). Prints one line per file that still
differs (and the counts); exits 1 when any does.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

TIME_KEYS = {"seconds", "wall_s", "wall_s_total", "steps_per_s", "t", "t_start", "time", "elapsed_s", "episode_times"}


def _manifest(root: Path) -> dict[str, str]:
    return {line.split()[1]: line.split()[0] for line in (root / "manifest.txt").read_text().splitlines()}


def _strip(value, root: str):
    if isinstance(value, dict):
        return {k: _strip(v, root) for k, v in value.items() if k not in TIME_KEYS}
    if isinstance(value, (list, tuple)):
        return [_strip(v, root) for v in value]
    if isinstance(value, str):  # the output root, and the checkout a command ran from (argv[0])
        value = value.replace(root, "<OUT>")
        return "lerobot_roman/" + value.split("/lerobot_roman/", 1)[1] if value.startswith("/") and \
            "/lerobot_roman/" in value else value
    return value


def _tensors_equal(a, b) -> bool:
    import numpy as np
    import torch

    if isinstance(a, dict) and isinstance(b, dict):
        ka, kb = [k for k in a if k not in TIME_KEYS], [k for k in b if k not in TIME_KEYS]
        return ka == kb and all(_tensors_equal(a[k], b[k]) for k in ka)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_tensors_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor):
        return a.dtype == b.dtype and a.shape == b.shape and torch.equal(a, b)
    if isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    if type(a) is not type(b):
        return False
    if isinstance(a, float) and a != a and b != b:  # NaN (e.g. no finished episode yet) equals NaN
        return True
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001  (objects without a value equality: compare their pickled state)
        return _tensors_equal(vars(a), vars(b)) if hasattr(a, "__dict__") else False


def same(rel: str, a_root: Path, b_root: Path) -> bool:
    a, b = a_root / rel, b_root / rel
    name = Path(rel).name
    if name == "eval_table.json":
        return [r["cells"] for r in json.loads(a.read_text())["results"]] == \
               [r["cells"] for r in json.loads(b.read_text())["results"]]
    if name == "eval_table.md":
        rows = lambda p: [ln for ln in p.read_text().splitlines() if ln.startswith("|")]  # noqa: E731
        return rows(a) == rows(b)
    if name == "hybrid_config.json":  # B may document more knobs (new fields); every field A has must be equal
        ca, cb = (_strip(json.loads(p.read_text()), str(r)) for p, r in ((a, a_root), (b, b_root)))
        new = sorted(set(cb.get("config", {})) - set(ca.get("config", {})))
        if new:
            print(f"note: {rel}: B adds {len(new)} config fields ({', '.join(new)})")
        cb["config"] = {k: v for k, v in cb.get("config", {}).items() if k in ca.get("config", {})}
        return ca == cb
    if rel.endswith(".json"):
        return _strip(json.loads(a.read_text()), str(a_root)) == _strip(json.loads(b.read_text()), str(b_root))
    if rel.endswith(".jsonl"):
        la = [_strip(json.loads(x), str(a_root)) for x in a.read_text().splitlines() if x.strip()]
        lb = [_strip(json.loads(x), str(b_root)) for x in b.read_text().splitlines() if x.strip()]
        return la == lb
    if rel.endswith(".pt"):
        import torch

        return _tensors_equal(torch.load(a, weights_only=False), torch.load(b, weights_only=False))
    return False


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    args = ap.parse_args(argv)
    ma, mb = _manifest(args.a), _manifest(args.b)
    only = sorted(set(ma) ^ set(mb))
    byte_same = [f for f in ma if mb.get(f) == ma[f]]
    differ = [f for f in sorted(set(ma) & set(mb))
              if mb[f] != ma[f] and not same(f, args.a.resolve(), args.b.resolve())]
    for f in only:
        print(f"only in {'A' if f in ma else 'B'}: {f}")
    for f in differ:
        print(f"differs: {f}")
    print(f"{len(ma)} files: {len(byte_same)} byte-identical, "
          f"{len(set(ma) & set(mb)) - len(byte_same) - len(differ)} equal up to paths and wall-clock times, "
          f"{len(differ)} different, {len(only)} in one output only")
    return 1 if differ or only else 0


if __name__ == "__main__":
    sys.exit(main())
