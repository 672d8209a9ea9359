"""The pose estimator: one small fully-convolutional network per camera, from an RGB frame to each point's pixel
and whether the camera sees it.

The paper's vision system is an object detection and pose estimation network (a VGG-16 backbone fine-tuned on
images captured and labelled in its simulator) that predicts the 3D position of every object of interest. No
pretrained weights can be downloaded here, so ours is trained from scratch on CPU, and it exploits what our lab's
cameras are: orthographic (``lerobot_roman.vision.cameras``), so a pixel fixes two world coordinates and the two
cameras together the whole point, without depth. Per camera:

    image (3, H, W) + 2 coordinate channels
      -> conv 16, stride 2 -> conv 32, stride 2 -> 3 x conv 32 (dilation 1, 2, 4)   (H/4 x W/4 features)
      -> 1 x 1 conv: a heatmap per point -> spatial soft-argmax: the point's (u, v) in pixels
      -> the features' spatial mean and max -> linear: each point's visibility logit (read globally: a heatmap
         read where the point is found cannot tell an occluded point from a visible one, since both are looked for
         in the same place)
      -> (a calibrated checkpoint, ``confidence="accuracy"``) the features' mean and max, and per point the
         heatmap's peak, entropy and spread and the visibility logit -> an MLP: each point's logit that the
         estimate lies within ``within_cm`` of the truth (:mod:`lerobot_roman.vision.calibrate`); the observer
         then reads the smaller of it and the visibility logit (seen, and found)

Each camera's network sees only its own frame; :class:`PoseEstimator` holds both, and its checkpoint (a
safetensors file and a JSON config: the points, the image size, the cameras' geometry from the training dataset)
is everything :class:`lerobot_roman.vision.observer.VisionObserver` needs at run time.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
from torch import Tensor, nn

from lerobot_roman import spec

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
FORMAT = "lerobot_roman.vision.estimator/1"
CONFIDENCES = ("visibility", "accuracy")
PRIOR_SAMPLES = 256  # positions per point a checkpoint keeps for its conditional prior (EstimatorConfig.prior_samples)
SCENE_SAMPLES = 1024  # whole scenes (every point's position) a checkpoint keeps (EstimatorConfig.scene_samples)
N_STATS = 4  # per point, what the accuracy head reads besides the global features (heatmap_stats + the vis logit)


@dataclass
class EstimatorConfig:
    """What a checkpoint's network is and what it measures.

    Args:
        points: the points it locates, in order (default :data:`spec.EXTERO_POINTS`).
        cameras: the camera names, each with its own network.
        image_size: (height, width) of the frames it takes.
        width: channels of the feature maps (the first layer has half).
        camera_geometry: per camera ``{"centre", "right", "up", "extent", "size"}`` (from the training dataset's
            ``meta/roman.json``), so pixels can be turned into world coordinates without the simulator.
        prior: the points' median positions where a camera saw them in training (3P floats): where the observer puts a
            coordinate that no camera has seen yet in an episode.
        confidence: what each point's logit says: ``"visibility"`` (the camera sees the point's body, the
            segmentation label it is trained on) or ``"accuracy"`` (the estimate lies within ``within_cm`` of the
            truth: a head fitted by ``lerobot-roman vision-calibrate``).
        within_cm: the distance an ``"accuracy"`` head was fitted to (None for ``"visibility"``).
        point_within_cm: the points whose heads were fitted to another distance (``{point: cm}``; e.g. the rack,
            into which the vial is inserted, at 0.5 cm), the others at ``within_cm``.
        prior_samples: per point, up to :data:`PRIOR_SAMPLES` of its positions in training frames where a camera
            saw it (``{point: [[x, y, z], ...]}``): a coordinate no camera has measured yet in an episode takes their
            median among those whose measured coordinates lie near the point's (the vial seen from above in the
            drawer's box stands at the box's height), before the plain ``prior``.
        scene_samples: up to :data:`SCENE_SAMPLES` whole scenes of the frames it was last fitted on (each a list of
            3P floats: every point's true position, seen or hidden): under ``unseen="scene"`` a point no camera has
            counted yet takes its median over the scenes whose counted coordinates lie nearest the observed ones
            (the rack and the vial hidden in the closed cabinet and drawer at S7's start stand where they were in
            training scenes that looked like this one).
        calibrated: with ``"accuracy"``, the cameras that have a fitted head (None: all of them); the others read
            their visibility. A camera added to a calibrated checkpoint (``vision-train --init``) has none until
            ``vision-calibrate --cameras`` fits it.
    """

    points: tuple[str, ...] = spec.EXTERO_POINTS
    cameras: tuple[str, ...] = ("top", "side")
    image_size: tuple[int, int] = (128, 128)
    width: int = 32
    camera_geometry: dict = field(default_factory=dict)
    prior: list[float] | None = None
    confidence: str = "visibility"
    within_cm: float | None = None
    point_within_cm: dict | None = None
    prior_samples: dict | None = None
    calibrated: tuple[str, ...] | None = None
    scene_samples: list | None = None

    def __post_init__(self):
        if self.confidence not in CONFIDENCES:
            raise ValueError(f"confidence must be one of {CONFIDENCES}, got {self.confidence!r}")
        if self.calibrated is not None:
            self.calibrated = tuple(self.calibrated)
            extra = [c for c in self.calibrated if c not in self.cameras]
            if extra:
                raise ValueError(f"calibrated cameras {extra} are not among the checkpoint's {list(self.cameras)}")

    def has_head(self, camera: str) -> bool:
        """Whether ``camera``'s confidence is a fitted accuracy head (else its visibility logit)."""
        return self.confidence == "accuracy" and (self.calibrated is None or camera in self.calibrated)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["format"] = FORMAT
        return d

    @classmethod
    def from_dict(cls, d: dict) -> EstimatorConfig:
        if d.get("format") != FORMAT:
            raise ValueError(f"not a pose-estimator checkpoint (format {d.get('format')!r}, expected {FORMAT!r}); "
                             "train one with `lerobot-roman vision-train`")
        return cls(points=tuple(d["points"]), cameras=tuple(d["cameras"]), image_size=tuple(d["image_size"]),
                   width=int(d["width"]), camera_geometry=dict(d.get("camera_geometry", {})),
                   prior=d.get("prior"), confidence=d.get("confidence", "visibility"), within_cm=d.get("within_cm"),
                   point_within_cm=d.get("point_within_cm"), prior_samples=d.get("prior_samples"),
                   calibrated=d.get("calibrated"), scene_samples=d.get("scene_samples"))


def _coords(h: int, w: int) -> Tensor:
    ys = torch.linspace(-1.0, 1.0, h).view(1, 1, h, 1).expand(1, 1, h, w)
    xs = torch.linspace(-1.0, 1.0, w).view(1, 1, 1, w).expand(1, 1, h, w)
    return torch.cat([xs, ys], dim=1)


def heatmap_stats(prob: Tensor, grid_u: Tensor, grid_v: Tensor, uv: Tensor) -> Tensor:
    """Per point, how sure a heatmap is of its point (B, P, 3): the log of its peak probability, its entropy over
    the log of its cell count (0 = one cell, 1 = uniform), and the log of 1 + its spread in pixels around the
    soft-argmax (two peaks far apart: a large spread, the soft-argmax between them)."""
    b, p, gh, gw = prob.shape
    flat = prob.reshape(b, p, -1)
    peak = flat.amax(dim=-1).clamp(min=1e-12).log()
    entropy = -(flat * flat.clamp(min=1e-12).log()).sum(-1) / math.log(gh * gw)
    du = grid_u - uv[..., 0].view(b, p, 1, 1)
    dv = grid_v - uv[..., 1].view(b, p, 1, 1)
    spread = (prob * (du * du + dv * dv)).sum(dim=(2, 3)).clamp(min=0).sqrt()
    return torch.stack([peak, entropy, torch.log1p(spread)], dim=-1)


class ConfidenceHead(nn.Module):
    """Each point's logit that its estimate is right, from the global features (2C) and per point the heatmap's
    :func:`heatmap_stats` and the visibility logit (P x N_STATS)."""

    def __init__(self, n_points: int, width: int, hidden: int = 128):
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(2 * width + N_STATS * n_points, hidden), nn.SiLU(),
                                 nn.Linear(hidden, n_points))

    def forward(self, glob: Tensor, stats: Tensor) -> Tensor:
        return self.mlp(torch.cat([glob, stats.flatten(1)], dim=1))


class CameraNet(nn.Module):
    """One camera's network: frame -> per-point (u, v) in pixels and a visibility logit (or, with
    ``accuracy=True``, the smaller of it and the logit of :class:`ConfidenceHead`: the view counts a point where it
    both sees the point's body and is calibrated to have found it. The head alone counted the side view's estimate
    of the vial hidden in the drawer's box, 28 cm off, at 0.74; its visibility there is 0.18)."""

    def __init__(self, n_points: int, image_size: tuple[int, int], width: int = 32, accuracy: bool = False):
        super().__init__()
        h, w = image_size
        if h % 4 or w % 4:
            raise ValueError(f"image_size must be a multiple of 4 in both dimensions, got {image_size}")
        half = max(8, width // 2)
        act = nn.SiLU
        self.trunk = nn.Sequential(
            nn.Conv2d(5, half, 3, stride=2, padding=1), act(),
            nn.Conv2d(half, width, 3, stride=2, padding=1), act(),
            nn.Conv2d(width, width, 3, padding=1), act(),
            nn.Conv2d(width, width, 3, padding=2, dilation=2), act(),
            nn.Conv2d(width, width, 3, padding=4, dilation=4), act(),
        )
        self.heat = nn.Conv2d(width, n_points, 1)
        self.vis = nn.Linear(2 * width, n_points)
        self.conf = ConfidenceHead(n_points, width) if accuracy else None
        self.register_buffer("coords", _coords(h, w), persistent=False)
        gh, gw = h // 4, w // 4
        # pixel coordinates of the feature grid's cell centres (each cell covers 4 x 4 pixels)
        self.register_buffer("grid_u", ((torch.arange(gw) + 0.5) * 4.0).view(1, 1, 1, gw), persistent=False)
        self.register_buffer("grid_v", ((torch.arange(gh) + 0.5) * 4.0).view(1, 1, gh, 1), persistent=False)

    def heatmaps(self, images: Tensor) -> tuple[Tensor, Tensor]:
        """The per-point heatmap logits (B, P, H/4, W/4) and the features (B, C, H/4, W/4)."""
        x = torch.cat([images, self.coords.expand(images.shape[0], -1, -1, -1)], dim=1)
        f = self.trunk(x)
        return self.heat(f), f

    def readout(self, images: Tensor) -> dict[str, Tensor]:
        """Everything the heads read: ``uv`` (B, P, 2) pixels, ``vis`` (B, P) visibility logits, ``heat`` (B, P,
        H/4, W/4) heatmap logits, ``glob`` (B, 2C) the features' spatial mean and max, ``stats`` (B, P, N_STATS)."""
        heat, f = self.heatmaps(images)
        b, p, gh, gw = heat.shape
        prob = torch.softmax(heat.view(b, p, -1), dim=-1).view(b, p, gh, gw)
        uv = torch.stack([(prob * self.grid_u).sum(dim=(2, 3)), (prob * self.grid_v).sum(dim=(2, 3))], dim=-1)
        glob = torch.cat([f.mean(dim=(2, 3)), f.amax(dim=(2, 3))], dim=1)
        vis = self.vis(glob)
        stats = torch.cat([heatmap_stats(prob, self.grid_u, self.grid_v, uv), vis.unsqueeze(-1)], dim=-1)
        return {"uv": uv, "vis": vis, "heat": heat, "glob": glob, "stats": stats}

    def forward(self, images: Tensor, with_heat: bool = False):
        """``images`` (B, 3, H, W) float in [0, 1] -> ``uv`` (B, P, 2) pixels, the confidence logit (B, P) (the
        visibility's, or the accuracy head's where there is one) (and the heatmap logits with ``with_heat``)."""
        r = self.readout(images)
        logit = r["vis"] if self.conf is None else torch.minimum(self.conf(r["glob"], r["stats"]), r["vis"])
        if with_heat:
            return r["uv"], logit, r["heat"]
        return r["uv"], logit


class PoseEstimator(nn.Module):
    """Both cameras' networks (:class:`CameraNet`), saved and loaded as one checkpoint folder."""

    def __init__(self, config: EstimatorConfig):
        super().__init__()
        self.config = config
        self.nets = nn.ModuleDict({c: CameraNet(len(config.points), config.image_size, config.width,
                                                config.has_head(c)) for c in config.cameras})

    def forward(self, images: dict[str, Tensor], with_heat: bool = False) -> dict[str, tuple]:
        """``images[cam]`` (B, 3, H, W) in [0, 1] -> ``{cam: (uv (B, P, 2), vis_logit (B, P))}`` (+ the heatmap
        logits with ``with_heat``, for training)."""
        return {c: self.nets[c](images[c], with_heat) for c in self.config.cameras}

    @staticmethod
    def to_input(frames) -> Tensor:
        """uint8 frames (H, W, 3) or (B, H, W, 3), numpy or torch -> float (B, 3, H, W) in [0, 1]."""
        t = torch.as_tensor(frames)
        if t.ndim == 3:
            t = t.unsqueeze(0)
        return t.permute(0, 3, 1, 2).float().div_(255.0)

    def save(self, folder: str | Path) -> Path:
        """Write ``config.json`` and ``model.safetensors`` into ``folder`` (atomically, file by file)."""
        from safetensors.torch import save_file

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / (WEIGHTS_FILE + ".partial")
        save_file({k: v.detach().contiguous() for k, v in self.state_dict().items()}, str(tmp))
        tmp.replace(folder / WEIGHTS_FILE)
        tmp = folder / (CONFIG_FILE + ".partial")
        tmp.write_text(json.dumps(self.config.to_dict(), indent=2) + "\n")
        tmp.replace(folder / CONFIG_FILE)
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> PoseEstimator:
        """A checkpoint written by :meth:`save`; a clear error when the folder is not one."""
        from safetensors.torch import load_file

        folder = Path(folder)
        if not (folder / CONFIG_FILE).is_file() or not (folder / WEIGHTS_FILE).is_file():
            raise FileNotFoundError(f"no pose-estimator checkpoint at {folder} (it needs {CONFIG_FILE} and "
                                    f"{WEIGHTS_FILE}); train one with `lerobot-roman vision-train`")
        cfg = EstimatorConfig.from_dict(json.loads((folder / CONFIG_FILE).read_text()))
        model = cls(cfg)
        state = load_file(str(folder / WEIGHTS_FILE))
        try:
            model.load_state_dict(state)
        except RuntimeError as e:
            raise ValueError(f"{folder / WEIGHTS_FILE} does not match its {CONFIG_FILE}: {e}") from e
        model.eval()
        return model
