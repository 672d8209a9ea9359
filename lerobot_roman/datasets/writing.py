"""Helpers shared by every writer of LeRobotDatasets in this package (generator, converter, robot recorder)."""

from __future__ import annotations

import contextlib

from lerobot_roman import spec


@contextlib.contextmanager
def skip_identity_image_embedding():
    """Skip LeRobot's per-frame image embedding while we write image-free episodes (4-5x faster).

    LeRobot 0.6.1's ``save_episode`` runs ``io_utils.embed_images`` (a row-by-row ``datasets.map`` of
    ``embed_table_storage``, about 3 ms per frame) on every episode. Without image, video or audio features that map
    returns the table unchanged, so while this context is active ``dataset_writer.embed_images`` returns the
    episode as it is when no feature needs embedding, and defers to the original otherwise.
    """
    from datasets.features.features import require_storage_embed
    from lerobot.datasets import dataset_writer

    original = getattr(dataset_writer, "embed_images", None)
    if original is None:  # another LeRobot version: nothing to skip
        yield
        return

    def embed_images(dataset):
        if any(require_storage_embed(f) for f in dataset.features.values()):
            return original(dataset)
        return dataset

    dataset_writer.embed_images = embed_images
    try:
        yield
    finally:
        dataset_writer.embed_images = original


def dataset_features(gating: bool, sim_state_size: int | None = None, dart: bool = False) -> dict[str, dict]:
    """The LeRobotDataset features of a generated dataset (LeRobot adds timestamp, frame_index, ... itself).

    ``gating`` adds ``expert_weights``; ``sim_state_size`` (``RomanLabEnv.sim_state_size``) adds ``sim_state``;
    ``dart`` adds ``executed_action`` (the perturbed command a DART episode executed; ``action`` is the label).
    """
    feats: dict[str, dict] = {
        spec.OBS_STATE_KEY: {
            "dtype": "float32", "shape": (len(spec.PROPRIO_NAMES),), "names": list(spec.PROPRIO_NAMES),
        },
        spec.OBS_ENV_STATE_KEY: {
            "dtype": "float32", "shape": (len(spec.EXTERO_NAMES),), "names": list(spec.EXTERO_NAMES),
        },
        spec.ACTION_KEY: {"dtype": "float32", "shape": (spec.ACTION_DIM,), "names": list(spec.ACTION_NAMES)},
        spec.NEXT_REWARD_KEY: {"dtype": "float32", "shape": (1,), "names": None},
        spec.NEXT_DONE_KEY: {"dtype": "bool", "shape": (1,), "names": None},
        spec.NEXT_SUCCESS_KEY: {"dtype": "bool", "shape": (1,), "names": None},
    }  # fmt: skip
    if gating:
        feats[spec.EXPERT_WEIGHTS_KEY] = {
            "dtype": "float32", "shape": (spec.N_SKILLS,), "names": list(spec.EXPERT_WEIGHT_NAMES),
        }  # fmt: skip
    if dart:
        feats[spec.EXECUTED_ACTION_KEY] = {"dtype": "float32", "shape": (spec.ACTION_DIM,), "names": list(spec.ACTION_NAMES)}
    if sim_state_size is not None:
        feats[spec.SIM_STATE_KEY] = {"dtype": "float32", "shape": (int(sim_state_size),), "names": None}
    return feats


def quiet_lerobot_logging() -> None:
    """Silence the page of "Could not load libtorchcodec" tracebacks that every LeRobotDataset load logs when
    FFmpeg's shared libraries are missing (LeRobot falls back to PyAV, which these state-only datasets never need)."""
    import logging

    logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)
