"""Small roman_moe checkpoints for the tests (randomly initialised, with processors, as lerobot-train writes them)."""

from __future__ import annotations

from pathlib import Path

import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils import constants

from lerobot_roman.policies.roman_moe import RomanMoeConfig, RomanMoePolicy, make_roman_moe_pre_post_processors

SMALL = dict(expert_hidden_dims=(32, 32), gating_hidden_dims=(16, 16))


def save_checkpoint(path: Path, variant: str = "moe", trained: tuple[str, ...] = ()) -> Path:
    """A randomly initialised roman_moe pretrained_model folder, with processors; the networks named in
    ``trained`` are flagged as trained."""
    cfg = RomanMoeConfig(
        device="cpu", variant=variant, **SMALL,
        input_features={constants.OBS_STATE: PolicyFeature(FeatureType.STATE, (9,)),
                        constants.OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (29,))},
        output_features={constants.ACTION: PolicyFeature(FeatureType.ACTION, (4,))},
    )  # fmt: skip
    torch.manual_seed(0)
    policy = RomanMoePolicy(cfg)
    for name in trained:
        policy.network(name).trained.fill_(1.0)
    policy.save_pretrained(path)
    pre, post = make_roman_moe_pre_post_processors(cfg)
    pre.save_pretrained(path)
    post.save_pretrained(path)
    return path
