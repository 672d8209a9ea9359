"""A Rerun view of the pose estimator: each camera's frames with the predicted and the true points, per frame.

    lerobot-roman vision-eval --checkpoint DIR --dataset DIR --rrd vision.rrd --episode 0
    rerun vision.rrd

Per frame (timeline ``frame``): ``<camera>/image``, ``<camera>/true`` (the simulator's points, green where the camera
sees them, grey where not), ``<camera>/predicted`` (the estimator's pixels, orange where it calls them visible, dark
where not), and per point the 3-D error of the fused estimate (``error_cm/<point>``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_roman import spec


def record_estimates(checkpoint: str | Path, dataset: str | Path, rrd: str | Path, episode: int | None = None,
                     max_frames: int = 500) -> int:
    """Write ``rrd`` for the frames of ``episode`` (default: the first held-out one) of ``dataset``; returns the
    number of frames logged."""
    import rerun as rr

    from lerobot_roman.vision.observer import VisionObserver
    from lerobot_roman.vision.train import load_frames

    obs = VisionObserver.from_checkpoint(checkpoint)
    frames = load_frames(dataset)
    eps = frames["episode"]
    if episode is None:
        episode = int(eps.min())
    idx = np.flatnonzero(eps == episode)[:max_frames]
    if len(idx) == 0:
        raise ValueError(f"{dataset} has no episode {episode} (episodes {int(eps.min())}..{int(eps.max())})")
    rrd = Path(rrd)
    rrd.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("lerobot_roman_vision", recording_id=f"vision-{Path(dataset).name}-{episode}")
    rec.save(str(rrd))
    labels = list(spec.EXTERO_POINTS)
    obs.reset()
    for k, i in enumerate(idx):
        rec.set_time("frame", sequence=k)
        images = {c: frames["images"][c][i] for c in frames["cameras"]}
        measured, prob = obs.estimate(images)
        points, _ = obs(images)
        for c in frames["cameras"]:
            rec.log(f"{c}/image", rr.Image(images[c]))
            vis = frames["visible"][c][i]
            rec.log(f"{c}/true", rr.Points2D(frames["uv"][c][i], labels=labels, radii=1.5,
                                              colors=np.where(vis[:, None], [[40, 200, 80]], [[150, 150, 150]])))
            pred_uv = obs.cameras[c].project(np.stack([_complete(measured[c][p], c, frames["points"][i][p])
                                                       for p in range(len(labels))]))
            rec.log(f"{c}/predicted", rr.Points2D(pred_uv, radii=1.0,
                                                   colors=np.where((prob[c] >= obs.threshold)[:, None],
                                                                   [[255, 140, 0]], [[90, 60, 20]])))
        err = np.linalg.norm(points.reshape(-1, 3) - frames["points"][i], axis=1) * 100.0
        for p, e in zip(labels, err):
            rec.log(f"error_cm/{p}", rr.Scalars(float(e)))
    rec.flush()
    return len(idx)


def _complete(measured_two: np.ndarray, cam: str, truth: np.ndarray) -> np.ndarray:
    """A 3-D point from a camera's two measured coordinates (the third, along its view, taken from ``truth``: it
    does not move the point in that camera's image)."""
    from lerobot_roman.vision.cameras import MEASURES

    out = np.array(truth, float)
    a, b = MEASURES[cam]
    out[a], out[b] = measured_two
    return out
