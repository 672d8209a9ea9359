"""The front page and the docs: every relative link resolves, and every `docs/…` or `benchmarks/…` path they name
in backticks exists (so a moved file cannot leave a dangling reference)."""

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", REPO / "benchmarks" / "README.md", *sorted((REPO / "docs").glob("*.md"))]
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
NAMED = re.compile(r"`((?:docs|benchmarks|hub_cards|lerobot_roman|tests)/[\w./-]+?)`")


def test_every_relative_link_resolves():
    broken = [f"{page.relative_to(REPO)} -> {target}" for page in PAGES for target in LINK.findall(page.read_text())
              if "://" not in target and not (page.parent / target).exists()]
    assert not broken, broken


def test_every_named_repository_path_exists():
    missing = []
    for page in PAGES:
        for name in NAMED.findall(page.read_text()):
            path = name.split("::")[0].rstrip("/.")
            if any(c in path for c in "<>*") or path.endswith(".rrd"):
                continue
            if not (REPO / path).exists():
                missing.append(f"{page.relative_to(REPO)}: {name}")
        if page.parent.name == "benchmarks":  # its table names result files relative to benchmarks/
            for name in re.findall(r"`(results/[\w./-]+?)`", page.read_text()):
                if not (page.parent / name.rstrip("/.")).exists():
                    missing.append(f"{page.relative_to(REPO)}: {name}")
    assert not missing, missing
