"""Helpers shared by every writer of LeRobotDatasets in this package (generator, converter, robot recorder)."""

from __future__ import annotations

import contextlib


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
