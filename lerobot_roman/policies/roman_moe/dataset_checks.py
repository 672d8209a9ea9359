"""What ``roman_moe`` reads from, and checks against, a training dataset before the first step.

Used by ``RomanMoePolicy`` when ``lerobot-train`` builds it with ``dataset_meta`` and by ``train-hybrid``
(:func:`lerobot_roman.rl.hybrid.load_demos`):

* :func:`dataset_facts`: the dataset's feature names, ``meta/roman.json`` sidecar and the skills of its task
  strings;
* :func:`resolve_target`: ``--policy.train_target`` checked against (or, for ``auto``, inferred from) them;
* :func:`check_feature_names`: a network's features present at their :data:`lerobot_roman.spec.OBS_NAMES`
  positions;
* :func:`load_label_table`: the gating network's per-frame labels (``expert_weights``), by frame ``index``.

Every error says what to do instead.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import torch
from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE
from torch import Tensor

from lerobot_roman import spec

from .configuration_roman_moe import RomanMoeConfig

NO_WEIGHTS_MSG = (
    "training the gating network needs the per-frame feature '" + spec.EXPERT_WEIGHTS_KEY + "' (7,) "
    "(the operator's expert weights, named spec.EXPERT_WEIGHT_NAMES), and the dataset at {root} has none. "
    "Generate gating demonstrations with `lerobot-roman demos --scenarios S1 ... S7` (they record it), or train an "
    "expert on this dataset with --policy.train_target=<skill>."
)


def _names(feature: dict | None) -> list[str] | None:
    if not feature:
        return None
    names = feature.get("names")
    if isinstance(names, dict):  # {"axes": [...]} style
        names = next(iter(names.values()), None)
    return list(names) if names is not None else None


def dataset_facts(ds_meta) -> dict:
    """What the policy needs to know about its training dataset (features, sidecar, skills of its task strings)."""
    root = Path(ds_meta.root)
    features = ds_meta.features
    sidecar = None
    sidecar_path = root / spec.ROMAN_META_FILE
    if sidecar_path.is_file():
        sidecar = json.loads(sidecar_path.read_text())
    tasks = getattr(ds_meta, "tasks", None)
    task_strings = [str(t) for t in tasks.index] if tasks is not None else []
    return {
        "root": root,
        "has_expert_weights": spec.EXPERT_WEIGHTS_KEY in features,
        "sidecar": sidecar,
        "task_skills": {spec.skill_from_task_string(t) for t in task_strings},
        "state_names": _names(features.get(OBS_STATE)),
        "env_names": _names(features.get(OBS_ENV_STATE)),
    }


def _dataset_skill(facts: dict) -> str | None:
    sidecar = facts["sidecar"] or {}
    if sidecar.get("kind") == "skill" and sidecar.get("skill") in spec.SKILLS:
        return sidecar["skill"]
    skills = facts["task_skills"]
    if len(skills) == 1 and None not in skills:
        return next(iter(skills))
    return None


def resolve_target(config: RomanMoeConfig, facts: dict) -> str:
    """``config.train_target`` checked against (or, for ``auto``, inferred from) the dataset."""
    requested = config.train_target
    if config.variant == "monolithic":
        return "monolithic"
    is_gating = facts["has_expert_weights"] or (facts["sidecar"] or {}).get("kind") == "gating"
    skill = _dataset_skill(facts)
    if requested == "auto":
        if is_gating:
            return "gating"
        if skill is None:
            raise ValueError(
                f"cannot infer which network to train from the dataset at {facts['root']}: it has no "
                f"'{spec.EXPERT_WEIGHTS_KEY}' feature, no {spec.ROMAN_META_FILE} naming a skill, and its task strings "
                f"are not one skill's description; pass --policy.train_target=<{'|'.join(spec.SKILLS)}|gating>"
            )
        return skill
    if requested == "gating":
        return "gating"  # missing expert_weights is reported by the caller with the how-to (NO_WEIGHTS_MSG)
    if is_gating:
        raise ValueError(
            f"--policy.train_target={requested} contradicts the dataset at {facts['root']}: it is a gating (MN) "
            f"dataset (it has '{spec.EXPERT_WEIGHTS_KEY}'); use --policy.train_target=gating or a {requested} "
            f"skill dataset"
        )
    if skill is not None and skill != requested:
        raise ValueError(
            f"--policy.train_target={requested} contradicts the dataset at {facts['root']}, which holds "
            f"demonstrations of '{skill}'; use --policy.train_target={skill} (or auto) or the {requested} dataset"
        )
    return requested


def check_feature_names(target: str, needed: tuple[str, ...], facts: dict) -> None:
    """The target network's features must be in the dataset, at their :data:`spec.OBS_NAMES` positions."""
    state, env = facts["state_names"], facts["env_names"]
    if state is None and env is None:
        logging.warning("roman_moe: the dataset's observation features carry no names; assuming the spec layout")
        return
    layout = [*(state or []), *(env or [])]
    missing = [n for n in needed if n not in layout]
    if missing:
        raise ValueError(
            f"network '{target}' needs observation features missing from the dataset's {OBS_STATE}/"
            f"{OBS_ENV_STATE} names: {missing}"
        )
    if (state is not None and tuple(state) != spec.PROPRIO_NAMES) or (
        env is not None and tuple(env) != spec.EXTERO_NAMES
    ):
        moved = [n for n in needed if layout.index(n) != spec.OBS_NAMES.index(n)]
        if moved:
            raise ValueError(
                f"network '{target}': the dataset's observation layout differs from lerobot_roman.spec "
                f"({OBS_STATE} = PROPRIO_NAMES, {OBS_ENV_STATE} = EXTERO_NAMES); features out of place: {moved}"
            )


def load_label_table(root: Path) -> Tensor:
    """``expert_weights`` of every frame of the dataset at ``root``, indexed by the global frame ``index``."""
    import pyarrow.parquet as pq

    files = sorted((root / "data").glob("**/*.parquet"))
    if not files:
        raise ValueError(f"no data parquet files under {root / 'data'} to read '{spec.EXPERT_WEIGHTS_KEY}' from")
    index_parts, weight_parts = [], []
    for f in files:
        table = pq.read_table(f, columns=["index", spec.EXPERT_WEIGHTS_KEY])
        index_parts.append(np.asarray(table.column("index").to_numpy(), dtype=np.int64))
        weight_parts.append(np.asarray(table.column(spec.EXPERT_WEIGHTS_KEY).to_pylist(), dtype=np.float32))
    index = np.concatenate(index_parts)
    weights = np.concatenate(weight_parts).reshape(len(index), spec.N_SKILLS)
    out = torch.full((int(index.max()) + 1, spec.N_SKILLS), float("nan"))
    out[torch.from_numpy(index)] = torch.from_numpy(weights)
    return out
