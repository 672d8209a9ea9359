"""Write a checkpoint as a local release under ``models/``: the policy files and our model card (README.md).

    python benchmarks/release.py --policy.path <OUT>/stage2/gating/checkpoints/selected/pretrained_model \\
        --out models/roman_moe_stage2 --results <table>.md --command "lerobot-roman run --full ..."

The card holds the results table (``--results``: an ``eval-table`` Markdown file) and the command that made the
checkpoint; ``lerobot-eval --policy.path=<out>`` loads the folder as it is, and ``lerobot_roman.hub.push_policy``
shares it on the Hub later.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lerobot_roman.hub import save_release


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy.path", dest="policy_path", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--results", type=Path, default=None, help="an eval-table .md for the card")
    p.add_argument("--command", required=True, help="the command that made the checkpoint")
    p.add_argument("--repo-id", default="<repo_id>", help="the Hub repo id the card names")
    a = p.parse_args()
    out = save_release(a.policy_path, a.out, results_md=a.results, command=a.command, repo_id=a.repo_id)
    print(f"release: {out} ({sum(f.stat().st_size for f in out.iterdir()) / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
