"""The MuJoCo lab as Rerun geometry: shapes logged once (static), then one ``Transform3D`` per body per frame.

Entity layout (all under ``/lab``, so nothing collides with LeRobot's ``/observation.*`` and ``/action.*``)::

    /lab                      ViewCoordinates RIGHT_HAND_Z_UP (the MJCF's world frame: x forward, y left, z up)
    /lab/bodies/<body>        Transform3D: the body's world pose (static for bodies welded to the world)
    /lab/bodies/<body>/boxes  Boxes3D / cylinders / capsules / ellipsoids (all primitives of one kind, one batch)
    /lab/bodies/<body>/mesh_<k>  Mesh3D in body coordinates (the geom's pose is baked into the vertices)

Which geoms are drawn (MuJoCo's geom groups, see ``lerobot_roman/env/assets/lab.xml``):

* group 1 (markers such as the rack target) and group 2 (the lab's fixtures) always;
* the Panda's group 0 *visual* meshes only for bodies whose visual meshes are small (<= ``VISUAL_FACE_BUDGET``
  faces in all, i.e. the fingers); every other Panda link is drawn with its group 3 *collision* mesh (100-300
  faces instead of 7k-22k), coloured like the visual mesh it replaces. This is the env's ``render_quality="fast"``
  choice too, and it keeps an .rrd of the whole lab around 100 KB of static geometry;
* groups 4-5 never; planes never (the floor, 75 cm below the table top, would only make the 3D view zoom out);
  fully transparent geoms never.

:func:`log_lab_frame` is the live entry point (one call per control step, e.g. from a LeRobot robot's
``get_observation`` while ``lerobot-record --display_data=true`` runs); :meth:`LabGeometry.body_pose_columns` is
the bulk path used by ``lerobot-roman viz``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lerobot_roman import spec

LAB = "/lab"
BODIES = f"{LAB}/bodies"
VISUAL_FACE_BUDGET = 2000  # a body's visual meshes are drawn when they have at most this many faces in all

# mjtGeom values (mujoco.mjtGeom), repeated so this module imports without mujoco until a model is given
_PLANE, _HFIELD, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH = 0, 1, 2, 3, 4, 5, 6, 7
_VISUAL_GROUP, _COLLISION_GROUP = 0, 3
_ALWAYS_GROUPS = (1, 2)


def _entity_name(name: str | None, fallback: str) -> str:
    """A body/geom name usable as one entity-path part (MuJoCo names may be empty or contain '/')."""
    if not name:
        return fallback
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", name)


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def _quat_rotate(q_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (N, 3) by the unit quaternion ``q_wxyz``."""
    w, x, y, z = q_wxyz
    r = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    return np.asarray(v, dtype=np.float64) @ r.T


def _vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (Rerun shades a Mesh3D only when it has normals)."""
    tri = verts[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    vn = np.zeros_like(verts)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    n = np.linalg.norm(vn, axis=1, keepdims=True)
    return vn / np.where(n > 0, n, 1.0)


def _rgba8(rgba: np.ndarray) -> tuple[int, int, int, int]:
    return tuple(int(round(float(c) * 255)) for c in np.clip(rgba, 0.0, 1.0))  # type: ignore[return-value]


@dataclass
class _BodyShapes:
    """The drawable geoms of one body, grouped by Rerun archetype."""

    name: str
    body_id: int
    static: bool  # welded to the world: its pose never changes
    boxes: list[dict] = field(default_factory=list)
    cylinders: list[dict] = field(default_factory=list)
    capsules: list[dict] = field(default_factory=list)
    ellipsoids: list[dict] = field(default_factory=list)
    meshes: list[dict] = field(default_factory=list)

    @property
    def empty(self) -> bool:
        return not (self.boxes or self.cylinders or self.capsules or self.ellipsoids or self.meshes)

    @property
    def path(self) -> str:
        return f"{BODIES}/{self.name}"


class LabGeometry:
    """Rerun geometry of a compiled MuJoCo model (by default the ROMAN lab).

    ``LabGeometry(model).log_static(recording)`` logs every drawable geom once; per frame, log the poses of
    :attr:`moving` bodies, either one frame at a time with :meth:`log_poses` or a whole episode with
    :meth:`body_pose_columns` + ``send_columns``.
    """

    def __init__(self, model=None):
        if model is None:
            from lerobot_roman.env.assets import load_lab_model

            model = load_lab_model()
        import mujoco

        self.model = model
        m = model
        self.bodies: list[_BodyShapes] = []
        used: set[str] = set()
        for b in range(m.nbody):
            name = _entity_name(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b), f"body_{b}")
            if name in used:
                name = f"{name}_{b}"
            used.add(name)
            shapes = _BodyShapes(name=name, body_id=b, static=(b == 0 or int(m.body_weldid[b]) == 0))
            self._collect(shapes)
            if not shapes.empty:
                self.bodies.append(shapes)
        self.moving: list[_BodyShapes] = [s for s in self.bodies if not s.static]
        self.moving_ids = np.array([s.body_id for s in self.moving], dtype=int)
        self.moving_paths = [s.path for s in self.moving]

    # ------------------------------------------------------------------------------------------------ building
    def _drawn_geoms(self, body: int) -> list[int]:
        m = self.model
        geoms = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) == body]
        visual = [g for g in geoms if int(m.geom_group[g]) == _VISUAL_GROUP]
        collision = [g for g in geoms if int(m.geom_group[g]) == _COLLISION_GROUP]
        visual_faces = sum(int(m.mesh_facenum[m.geom_dataid[g]]) for g in visual if int(m.geom_type[g]) == _MESH)
        use = [g for g in geoms if int(m.geom_group[g]) in _ALWAYS_GROUPS]
        if visual and visual_faces <= VISUAL_FACE_BUDGET:
            use += visual
        elif collision:
            use += collision
        else:
            use += visual
        return sorted(use)

    def _colour(self, g: int, body: int) -> tuple[int, int, int, int]:
        m = self.model
        rgba = m.mat_rgba[m.geom_matid[g]] if int(m.geom_matid[g]) >= 0 else m.geom_rgba[g]
        if int(m.geom_group[g]) == _COLLISION_GROUP:
            # a collision mesh standing in for the visual mesh takes that visual mesh's colour (the Panda's white)
            for v in range(m.ngeom):
                if int(m.geom_bodyid[v]) == body and int(m.geom_group[v]) == _VISUAL_GROUP:
                    rgba = m.mat_rgba[m.geom_matid[v]] if int(m.geom_matid[v]) >= 0 else m.geom_rgba[v]
                    break
            rgba = np.array([*rgba[:3], 1.0])
        return _rgba8(rgba)

    def _collect(self, s: _BodyShapes) -> None:
        m = self.model
        for g in self._drawn_geoms(s.body_id):
            kind = int(m.geom_type[g])
            size = m.geom_size[g].astype(np.float64)
            pos = m.geom_pos[g].astype(np.float64)
            quat = m.geom_quat[g].astype(np.float64)  # wxyz, in the body frame
            colour = self._colour(g, s.body_id)
            if colour[3] == 0 or kind in (_PLANE, _HFIELD):
                continue
            item = {"pos": pos, "quat": _wxyz_to_xyzw(quat), "color": colour}
            if kind == _BOX:
                s.boxes.append({**item, "half": size[:3]})
            elif kind == _CYLINDER:
                s.cylinders.append({**item, "radius": size[0], "length": 2 * size[1]})
            elif kind == _CAPSULE:
                # Rerun's capsule runs from its translation along +z for `length`; MuJoCo's is centred on the geom
                start = pos + _quat_rotate(quat, np.array([[0.0, 0.0, -size[1]]]))[0]
                s.capsules.append({**item, "pos": start, "radius": size[0], "length": 2 * size[1]})
            elif kind in (_SPHERE, _ELLIPSOID):
                half = np.full(3, size[0]) if kind == _SPHERE else size[:3]
                s.ellipsoids.append({**item, "half": half})
            elif kind == _MESH:
                mid = int(m.geom_dataid[g])
                v0, nv = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
                f0, nf = int(m.mesh_faceadr[mid]), int(m.mesh_facenum[mid])
                verts = m.mesh_vert[v0 : v0 + nv].astype(np.float64)
                faces = m.mesh_face[f0 : f0 + nf].astype(np.uint32)
                verts = _quat_rotate(quat, verts) + pos  # bake the geom pose into the vertices
                s.meshes.append({"verts": verts.astype(np.float32), "faces": faces,
                                 "normals": _vertex_normals(verts, faces).astype(np.float32), "color": colour})

    # ------------------------------------------------------------------------------------------------ logging
    @property
    def n_faces(self) -> int:
        return sum(len(mesh["faces"]) for s in self.bodies for mesh in s.meshes)

    def log_static(self, recording=None) -> None:
        """Log the view coordinates and every body's shapes once (``static=True``), plus welded bodies' poses."""
        import rerun as rr

        solid = rr.components.FillMode.Solid
        rr.log(LAB, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, recording=recording)
        data = None
        for s in self.bodies:
            if s.static:
                if data is None:
                    import mujoco

                    data = mujoco.MjData(self.model)
                    mujoco.mj_kinematics(self.model, data)
                rr.log(s.path, rr.Transform3D(translation=data.xpos[s.body_id],
                                              quaternion=_wxyz_to_xyzw(data.xquat[s.body_id])),
                       static=True, recording=recording)
            if s.boxes:
                rr.log(f"{s.path}/boxes", rr.Boxes3D(
                    half_sizes=[b["half"] for b in s.boxes], centers=[b["pos"] for b in s.boxes],
                    quaternions=[b["quat"] for b in s.boxes], colors=[b["color"] for b in s.boxes],
                    fill_mode=solid), static=True, recording=recording)
            if s.cylinders:
                rr.log(f"{s.path}/cylinders", rr.Cylinders3D(
                    lengths=[c["length"] for c in s.cylinders], radii=[c["radius"] for c in s.cylinders],
                    centers=[c["pos"] for c in s.cylinders], quaternions=[c["quat"] for c in s.cylinders],
                    colors=[c["color"] for c in s.cylinders], fill_mode=solid), static=True, recording=recording)
            if s.capsules:
                rr.log(f"{s.path}/capsules", rr.Capsules3D(
                    lengths=[c["length"] for c in s.capsules], radii=[c["radius"] for c in s.capsules],
                    translations=[c["pos"] for c in s.capsules], quaternions=[c["quat"] for c in s.capsules],
                    colors=[c["color"] for c in s.capsules], fill_mode=solid), static=True, recording=recording)
            if s.ellipsoids:
                rr.log(f"{s.path}/ellipsoids", rr.Ellipsoids3D(
                    half_sizes=[e["half"] for e in s.ellipsoids], centers=[e["pos"] for e in s.ellipsoids],
                    quaternions=[e["quat"] for e in s.ellipsoids], colors=[e["color"] for e in s.ellipsoids],
                    fill_mode=solid), static=True, recording=recording)
            for k, mesh in enumerate(s.meshes):
                rr.log(f"{s.path}/mesh_{k}", rr.Mesh3D(
                    vertex_positions=mesh["verts"], triangle_indices=mesh["faces"], vertex_normals=mesh["normals"],
                    albedo_factor=mesh["color"]), static=True, recording=recording)

    def poses(self, data) -> tuple[np.ndarray, np.ndarray]:
        """World poses of the moving bodies in ``data`` (an MjData after mj_forward/mj_step): (N, 3), (N, 4) xyzw."""
        return (np.array(data.xpos[self.moving_ids], dtype=np.float32),
                _wxyz_to_xyzw(data.xquat[self.moving_ids]).astype(np.float32))

    def log_poses(self, data, recording=None) -> None:
        """Log the current pose of every moving body (one ``rr.log`` per body, at the recording's current time)."""
        import rerun as rr

        pos, quat = self.poses(data)
        for path, p, q in zip(self.moving_paths, pos, quat):
            rr.log(path, rr.Transform3D(translation=p, quaternion=q), recording=recording)

    def body_pose_columns(self, pos: np.ndarray, quat: np.ndarray) -> dict[str, Any]:
        """``{entity path: Transform3D columns}`` for a whole episode: ``pos`` (T, N, 3), ``quat`` (T, N, 4) xyzw."""
        import rerun as rr

        return {path: rr.Transform3D.columns(translation=pos[:, i], quaternion=quat[:, i])
                for i, path in enumerate(self.moving_paths)}


# --------------------------------------------------------------------------------------------------------------
# Live logging from a running lab (a rollout, or another engineer's LeRobot robot)
# --------------------------------------------------------------------------------------------------------------
_GEOMETRY: dict[int, LabGeometry] = {}


def geometry_for(model) -> LabGeometry:
    """The :class:`LabGeometry` of ``model`` (cached per model object; the lab's model is cached per process)."""
    key = id(model)
    if key not in _GEOMETRY:
        _GEOMETRY[key] = LabGeometry(model)
    return _GEOMETRY[key]


def _recording_id(recording) -> str | None:
    import rerun as rr

    rec = recording if recording is not None else rr.get_global_data_recording()
    return None if rec is None else str(rec.get_recording_id())


class LabFrameLogger:
    """Logs a running lab frame by frame into one recording (what :func:`log_lab_frame` uses under the hood).

    The static geometry and series styles are logged on the first :meth:`log`; the tool-centre-point trail keeps
    the last ``trail`` positions (call :meth:`reset` at an episode start to clear it).
    """

    def __init__(self, model, recording=None, trail: int = 30, send_blueprint: bool = False):
        self.geometry = geometry_for(model)
        self.recording = recording
        self.trail_len = int(trail)
        self.trail: list[np.ndarray] = []
        self.send_blueprint = send_blueprint
        self._static_done = False

    def reset(self) -> None:
        self.trail = []

    def log(self, env, weights=None) -> None:
        import rerun as rr

        from lerobot_roman.viz import blueprint as bp

        rec = self.recording
        lab = env.unwrapped
        if weights is not None:
            weights = np.asarray(weights, dtype=np.float64).reshape(-1)
            if weights.shape != (spec.N_SKILLS,):
                raise ValueError(
                    f"weights must hold {spec.N_SKILLS} values, one per skill in the order "
                    f"{', '.join(spec.SKILLS)}; got {weights.size} values"
                )
        if not self._static_done:
            self.geometry.log_static(rec)
            bp.log_series_styles(rec)
            if self.send_blueprint:
                bp.send_lab_blueprint(rec)
            self._static_done = True
        self.geometry.log_poses(lab.data, rec)
        tcp = lab.scene.tcp().astype(np.float32)
        self.trail.append(tcp)
        del self.trail[: -self.trail_len]
        colour = bp.weights_colour(weights)
        rr.log(bp.EE_TCP, rr.Points3D([tcp], radii=bp.TCP_RADIUS, colors=[colour]), recording=rec)
        if len(self.trail) > 1:
            rr.log(bp.EE_TRAIL, rr.LineStrips3D([np.array(self.trail)], radii=bp.TRAIL_RADIUS, colors=[colour]),
                   recording=rec)
        fl, fr = lab.scene.finger_forces()
        rr.log(bp.GRIPPER_CLOSED, rr.Scalars(float(lab.controller.gripper_closed)), recording=rec)
        rr.log(bp.FINGER_FORCE, rr.Scalars([float(fl), float(fr)]), recording=rec)
        if weights is not None:
            for skill, wi in zip(spec.SKILLS, weights):
                rr.log(bp.weight_path(skill), rr.Scalars(float(wi)), recording=rec)


_LOGGERS: dict[tuple[str, int], LabFrameLogger] = {}


def log_lab_frame(env, weights=None, recording=None, send_blueprint: bool = True) -> LabFrameLogger | None:
    """Log the lab's current state to Rerun: body poses, the tool-centre point and its trail, the gripper, and
    (optionally) the seven expert weights. Returns the :class:`LabFrameLogger` it used.

    Like ``rr.log``, it does nothing (and returns None) while no recording is active, so a robot can call it on
    every ``get_observation`` whether or not ``--display_data=true`` was given.

    ``env`` is a RomanLabEnv (wrapped or not); ``weights`` is None or 7 floats in :data:`spec.SKILLS` order;
    ``recording`` is a ``rr.RecordingStream`` or None for the global one (the one ``lerobot-record
    --display_data=true`` logs to). Set the time first (``rr.set_time(...)``); otherwise Rerun's ``log_tick`` /
    ``log_time`` order the frames. Static geometry, view coordinates and series styles are logged once per
    recording and env; so is, with ``send_blueprint``, the layout of
    :func:`lerobot_roman.viz.blueprint.send_lab_blueprint` (3D lab, weights, and LeRobot's plots in a tab).
    Entities: ``/lab/bodies/*``, ``/ee/tcp``, ``/ee/trail``, ``/ee/gripper/*``, ``/weights/<skill>``: they sit
    beside LeRobot's ``/observation.*`` and ``/action.*`` without colliding.
    The returned logger's ``reset()`` clears the trail (call it when a new episode starts).
    """
    rec_id = _recording_id(recording)
    if rec_id is None:
        return None
    lab = env.unwrapped
    key = (rec_id, id(lab))
    logger = _LOGGERS.get(key)
    if logger is None:
        logger = _LOGGERS[key] = LabFrameLogger(lab.model, recording, send_blueprint=send_blueprint)
    logger.log(env, weights)
    return logger
