"""Stage 2 of a `lerobot-roman run --full` folder again, from another start checkpoint (e.g. BC + DAgger on push).

The start must hold the same eight networks as the run's BC checkpoint. Each expert whose weights differ from the
run's BC expert gets its own stage-2 run from the start (the run's settings: `RunConfig.hybrid_config`); an expert
whose weights are the same keeps the run's stage-2 result (its start was the same network). The experts are
assembled into the start's checkpoint, and the gating network's stage 2 runs over them. Every run is an ordinary
`train-hybrid` run folder under DEST (resumable: a finished one is kept).

    python benchmarks/stage2_from.py --out OUT --start dagger_push/checkpoints/last/pretrained_model \
        --dest stage2_dagger_push        # START and DEST relative to OUT

DEST/gating/checkpoints/selected/pretrained_model is the resulting ROMAN; DEST/stage2_from.json records what ran.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def changed_experts(base: Path, start: Path) -> list[str]:
    """The experts whose tensors differ between two checkpoints of the same networks."""
    import torch
    from safetensors.torch import load_file

    from lerobot_roman import spec

    a = load_file(str(base / "model.safetensors"))
    b = load_file(str(start / "model.safetensors"))
    if set(a) != set(b):
        raise SystemExit(f"{start} does not hold the same networks as {base} (its tensors differ by name)")
    return [s for s in spec.SKILLS
            if any(not torch.equal(a[k], b[k]) for k in a if k.startswith(f"experts.{s}."))]


def _rel(path: Path, out: Path) -> str:
    """``path`` relative to the run folder where it lies inside it (results travel), else as given."""
    try:
        return str(Path(path).relative_to(out))
    except ValueError:
        return str(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="a finished `lerobot-roman run --full` folder")
    ap.add_argument("--start", type=Path, required=True, help="the start checkpoint (relative to --out)")
    ap.add_argument("--dest", type=Path, required=True, help="where the new stage-2 runs go (relative to --out)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    from lerobot_roman import spec
    from lerobot_roman.pipeline.config import RunConfig
    from lerobot_roman.pipeline.job import Pipeline
    from lerobot_roman.pipeline.persistence import CONFIG_FILE
    from lerobot_roman.rl.hybrid import HybridTrainer
    from lerobot_roman.training import bc

    out = args.out.absolute()
    saved = json.loads((out / CONFIG_FILE).read_text())
    config = RunConfig(**{k: v for k, v in saved.items() if k in RunConfig.__dataclass_fields__})
    if not config.stage2:
        raise SystemExit(f"{out} is not a `lerobot-roman run --full` folder (run_config.json: stage2 false)")
    p = Pipeline(out, config, workers=args.workers)
    start, dest = out / args.start, out / args.dest
    changed = changed_experts(p.moe_checkpoint(), start)
    print(f"[stage2_from] experts that differ from the run's BC checkpoint: {', '.join(changed) or 'none'}",
          flush=True)

    def run(network: str, policy: Path, folder: Path) -> dict:
        if not (folder / "selected.json").is_file():
            t = time.perf_counter()
            HybridTrainer(config.hybrid_config(network, args.workers), str(policy), p.stage2_demos(network),
                          folder).run()
            print(f"[stage2_from] {network}: {time.perf_counter() - t:.0f} s", flush=True)
        summary = json.loads((folder / "summary.json").read_text())
        chosen = json.loads((folder / "selected.json").read_text())
        return {"network": network, "start": _rel(policy, out), "run": _rel(folder, out),
                "env_steps": summary["steps"], "wall_s": summary["wall_s_total"],
                "core_hours": round(summary["wall_s_total"] * args.workers / 3600, 3),
                "stopped": summary["stopped"], "selected_step": chosen["step"],
                "selected_success": chosen["success_rate"], "selected_episodes": chosen["episodes"]}

    rows = [run(s, start, dest / s) for s in changed]
    parts = {s: (dest / s if s in changed else p.stage2_run(s)) / "checkpoints" / "selected" / "pretrained_model"
             for s in spec.SKILLS}
    experts = dest / "experts" / "pretrained_model"
    if not (dest / "gating" / "selected.json").is_file():
        bc.assemble(start, parts, experts)
    rows.append(run("gating", experts, dest / "gating"))
    record = {"command": f"python benchmarks/stage2_from.py --out <OUT> --start {args.start} --dest {args.dest}",
              "start": str(args.start), "changed_experts": changed,
              "kept_from_run": [s for s in spec.SKILLS if s not in changed], "runs": rows,
              "core_hours": round(sum(r["core_hours"] for r in rows), 3),
              "result": _rel(dest / "gating" / "checkpoints" / "selected" / "pretrained_model", out)}
    (dest / "stage2_from.json").write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record, indent=2), flush=True)


if __name__ == "__main__":
    main()
