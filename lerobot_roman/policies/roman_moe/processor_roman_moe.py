"""Pre- and post-processors of the ``roman_moe`` policy (LeRobot's default steps, nothing ROMAN-specific)."""

from __future__ import annotations

from typing import Any

import torch

from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from .configuration_roman_moe import RomanMoeConfig


def make_roman_moe_pre_post_processors(
    config: RomanMoeConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Rename -> add batch dim -> device -> normalise, and unnormalise -> cpu.

    ``config.normalization_mapping`` is IDENTITY for every feature type: the observation normalisation lives
    inside the model, per network (see :class:`RomanMoeConfig`), and actions are already in [-1, 1]. The
    normaliser step is kept (with the dataset stats) so the saved pipeline has LeRobot's usual shape and a user
    can switch a feature type to MEAN_STD without new code.
    """
    return make_default_pre_post_processors(config, dataset_stats, normalizer_device=config.device)
