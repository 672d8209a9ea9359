"""The vision system at run time: the cameras' frames -> the nine exteroceptive points, the last known position
held where no camera sees a point (as the paper's vision system does).

    observer = VisionObserver.from_checkpoint("outputs/vision/checkpoints/last")
    observer.reset()
    points, seen = observer({"top": top_frame, "side": side_frame})   # (27,) metres, (9, 2) bool

Per frame, each camera's network (:mod:`lerobot_roman.vision.estimator`) gives every point's pixel and a
visibility probability; a camera whose probability is at least ``threshold`` measures the two world coordinates it
can see (``top``: x, y; ``side``: x, z; :func:`lerobot_roman.vision.cameras.fuse`), and a coordinate that neither
measures keeps its last value. On the first frame of an episode there is no last value: every point takes its
estimate whatever its visibility, so the first observation is the network's best guess rather than a zero.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_roman.vision.cameras import OrthoCamera, fuse


class VisionObserver:
    """Frames -> points with the last known position held (see the module docstring)."""

    def __init__(self, estimator, threshold: float = 0.5):
        import torch

        self.estimator = estimator.eval()
        self.threshold = float(threshold)
        cfg = estimator.config
        missing = [c for c in cfg.cameras if c not in cfg.camera_geometry]
        if missing:
            raise ValueError(f"the pose-estimator checkpoint has no geometry for camera(s) {missing}; it must be "
                             "trained on a `lerobot-roman vision-data` dataset (whose meta/roman.json holds it)")
        self.cameras = {c: OrthoCamera(c, np.asarray(g["centre"], float), np.asarray(g["right"], float),
                                       np.asarray(g["up"], float), float(g["extent"]), tuple(g["size"]))
                        for c, g in cfg.camera_geometry.items() if c in cfg.cameras}
        self._torch = torch
        self._last: np.ndarray | None = None

    @classmethod
    def from_checkpoint(cls, folder: str | Path, threshold: float = 0.5) -> VisionObserver:
        from lerobot_roman.vision.estimator import PoseEstimator

        return cls(PoseEstimator.load(folder), threshold)

    @property
    def image_size(self) -> tuple[int, int]:
        return tuple(self.estimator.config.image_size)

    def reset(self) -> None:
        """A new episode: forget the last known positions."""
        self._last = None

    def estimate(self, frames: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """The network's raw output for one set of frames: per camera the points' measured world coordinates
        (P, 2) and their visibility probabilities (P,)."""
        torch = self._torch
        with torch.inference_mode():
            out = self.estimator({c: self.estimator.to_input(frames[c]) for c in self.cameras})
        measured, prob = {}, {}
        for c, (uv, vis) in out.items():
            measured[c] = self.cameras[c].unproject(uv[0].double().numpy())
            prob[c] = torch.sigmoid(vis[0]).double().numpy()
        return measured, prob

    def __call__(self, frames: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """``(points (3P,), seen (P, n_cameras) bool)`` for this decision's frames."""
        measured, prob = self.estimate(frames)
        seen = {c: prob[c] >= self.threshold for c in self.cameras}
        n = len(next(iter(prob.values())))
        if self._last is None:  # first frame: every estimate, seen or not
            first = fuse(measured, {c: np.ones(n, bool) for c in self.cameras}, np.zeros((n, 3)))
            self._last = first
        self._last = fuse(measured, seen, self._last)
        return self._last.reshape(-1).copy(), np.stack([seen[c] for c in self.cameras], axis=1)

