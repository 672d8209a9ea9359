"""Where checkpoints live and the one check of ``--policy.path`` that every command taking it runs before any work.

A run folder (``train-bc``'s, ``lerobot-train``'s, ``train-hybrid``'s) keeps its latest checkpoint at
:data:`LAST_CHECKPOINT` (``checkpoints/last/pretrained_model``, LeRobot's layout). ``eval-table``, ``rollout``,
``train-hybrid``, ``dagger`` and ``failures`` accept the same three things as ``--policy.path``: a
``pretrained_model`` folder, a run folder holding :data:`LAST_CHECKPOINT`, or a Hub repo id ``owner/name``.
Anything else is refused by :func:`resolve_policy_path` with one message that names the problem and the fix
(instead of, say, huggingface_hub's repo-id grammar). :func:`load_roman_checkpoint` then fetches a Hub id and checks
that the folder holds a ``roman_moe`` policy.

Pure standard library: the commands import it to check their arguments before anything heavy is loaded.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

LAST_CHECKPOINT = Path("checkpoints") / "last" / "pretrained_model"  # inside a run folder (LeRobot's layout)
# A Hub repo id: owner/name, each starting and ending with a letter or digit, no "--" or ".." (huggingface_hub's)
_HUB_ID = re.compile(r"[A-Za-z0-9](?:[\w.-]*[A-Za-z0-9])?/[A-Za-z0-9](?:[\w.-]*[A-Za-z0-9])?")


def is_hub_repo_id(value: str) -> bool:
    return bool(_HUB_ID.fullmatch(value)) and "--" not in value and ".." not in value


def resolve_policy_path(value: str | os.PathLike) -> str:
    """``--policy.path`` as the command should load it, or a ValueError saying what to pass instead.

    An existing folder is returned as given, except a run folder (no ``config.json`` of its own, and a
    :data:`LAST_CHECKPOINT` or ``pretrained_model`` inside), which becomes that ``pretrained_model``; a Hub repo id
    passes on unchanged.
    """
    given = str(value)
    path = Path(given).expanduser()
    if path.is_dir():
        if not (path / "config.json").is_file():
            for sub in (LAST_CHECKPOINT, Path("pretrained_model")):
                if (path / sub).is_dir():
                    return str(Path(given) / sub)
        return given
    if not path.exists() and is_hub_repo_id(given):
        return given
    what = "not a folder" if path.exists() else "no such checkpoint folder"
    raise ValueError(f"--policy.path={given}: {what} (give a pretrained_model folder, a run folder with "
                     f"{LAST_CHECKPOINT.as_posix()}, or a Hub repo id owner/name)")


def load_roman_checkpoint(policy_path: str | os.PathLike) -> Path:
    """The local ``pretrained_model`` folder of a ``roman_moe`` checkpoint: ``policy_path`` resolved by
    :func:`resolve_policy_path`, a Hub repo id downloaded; a FileNotFoundError or ValueError naming what is wrong."""
    given = resolve_policy_path(policy_path)
    path = Path(given).expanduser()
    if not path.exists():  # a Hub repo id
        from huggingface_hub import snapshot_download

        try:
            path = Path(snapshot_download(repo_id=given, repo_type="model"))
        except Exception as e:  # noqa: BLE001  (say which lookup failed and how to fix it)
            raise FileNotFoundError(
                f"--policy.path={given}: no such local folder, and the Hub repo could not be downloaded "
                f"({type(e).__name__}: {e})"
            ) from e
    missing = [f for f in ("config.json", "model.safetensors") if not (path / f).is_file()]
    if missing:
        raise FileNotFoundError(f"--policy.path={path} is not a policy checkpoint: it has no {', '.join(missing)}")
    cfg = json.loads((path / "config.json").read_text())
    if cfg.get("type") != "roman_moe":
        raise ValueError(
            f"--policy.path={path} holds a {cfg.get('type')!r} policy; this command takes roman_moe checkpoints "
            f"(variant moe or monolithic). Use lerobot-eval --env.type=roman_lab for other policies"
        )
    return path.absolute()
