"""The lab's fixtures: where things are, when a skill's goal holds, and how each stage's start is laid out.

Everything here reads or writes MuJoCo state through names declared in ``assets/lab.xml``; the fixtures' dimensions
come from :mod:`lerobot_roman.env.geometry`. The goal predicates are geometric tests on the simulated state (so they
also hold while MuJoCo has put a resting body to sleep); which predicate is which skill's goal, and how its progress
is measured, is the skills' table (:mod:`lerobot_roman.env.skills`). Nothing is moved during an episode:
:meth:`LabScene.layout` only runs at reset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_roman.env.geometry import (
    BELT_HALF_X,
    BELT_TOP_Z,
    BELT_X,
    BELT_Y_MAX,
    BUTTON_LATCH_FRACTION,
    BUTTON_TRAVEL,
    CABINET_TOP_Z,
    CONVEYOR_LENGTH,
    DOOR_TRAVEL,
    DRAWER_TRAVEL,
    RACK_HALF,
    RACK_HOLE_DEPTH,
    RACK_HOLES,
    UNBOX_HALF,
    VIAL_HALF_LEN,
)
from lerobot_roman.env.skills import skill_def
from lerobot_roman.spec import EXTERO_POINTS, SKILLS

BELT_SPEED = 0.05  # m/s once the button has latched
HOME_RADIUS = 0.08  # m: the hand counts as "home" within this distance of the home site
PUSH_TOLERANCE = 0.05 * CONVEYOR_LENGTH  # the paper's goal: the rack within 5 % of the conveyor's length of its end
VIAL_UP_MIN = 0.9  # a vial standing in its hole may lean against the hole's wall (the holes are 8 mm wider)
FINGER_JOINTS = ("robot:panda0_finger_joint1", "robot:panda0_finger_joint2")


@dataclass
class Ids:
    sites: dict[str, int]
    bodies: dict[str, int]
    qpos: dict[str, int]  # joint name -> qpos address
    dof: dict[str, int]  # joint name -> dof address
    geoms: dict[str, int]


def _ids(model) -> Ids:
    import mujoco

    def site(n):
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n)
        if i < 0:
            raise KeyError(f"site {n!r} missing from the lab model")
        return i

    sites = {n: site(n) for n in (*EXTERO_POINTS, "home", "tcp", "vial_socket", *RACK_HOLES)}
    bodies = {
        n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)
        for n in ("drawer", "lid", "vial", "door", "rack", "belt", "button", "panda0_leftfinger", "panda0_rightfinger")
    }
    joints = ("drawer_slide", "lid_free", "vial_free", "door_hinge", "door_handle_spin", "rack_free", "belt_slide",
              "button_slide", *FINGER_JOINTS)
    qpos, dof = {}, {}
    for n in joints:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)
        qpos[n] = int(model.jnt_qposadr[j])
        dof[n] = int(model.jnt_dofadr[j])
    geoms = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g): g for g in range(model.ngeom)}
    geoms.pop(None, None)
    return Ids(sites, bodies, qpos, dof, geoms)


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


class LabScene:
    """Typed access to the lab's state plus the goal predicates of the seven skills."""

    def __init__(self, model, data):
        self.model, self.data = model, data
        self.ids = _ids(model)
        self.home = model.site_pos[self.ids.sites["home"]].copy()  # the home site hangs off the world body
        # rest poses (from the model's qpos0)
        self.lid_rest = model.qpos0[self.ids.qpos["lid_free"] : self.ids.qpos["lid_free"] + 3].copy()
        self.vial_rest = model.qpos0[self.ids.qpos["vial_free"] : self.ids.qpos["vial_free"] + 3].copy()
        self.rack_rest = model.qpos0[self.ids.qpos["rack_free"] : self.ids.qpos["rack_free"] + 3].copy()
        self.door_hinge_pos = model.body_pos[self.ids.bodies["door"]].copy()
        self._finger_bodies = (self.ids.bodies["panda0_leftfinger"], self.ids.bodies["panda0_rightfinger"])
        self.button_latched = False

    # --- reading the state ----------------------------------------------------------------------------------
    def point(self, name: str) -> np.ndarray:
        """World position of one of spec.EXTERO_POINTS (its site)."""
        return self.data.site_xpos[self.ids.sites[name]].copy()

    def points(self) -> np.ndarray:
        return np.concatenate([self.data.site_xpos[self.ids.sites[n]] for n in EXTERO_POINTS])

    def tcp(self) -> np.ndarray:
        return self.data.site_xpos[self.ids.sites["tcp"]].copy()

    def q(self, joint: str) -> float:
        return float(self.data.qpos[self.ids.qpos[joint]])

    def drawer_opening(self) -> float:
        return self.q("drawer_slide") / DRAWER_TRAVEL

    def door_opening(self) -> float:
        return self.q("door_hinge") / DOOR_TRAVEL

    def button_travel(self) -> float:
        return self.q("button_slide") / BUTTON_TRAVEL

    def body_pos(self, body: str) -> np.ndarray:
        return self.data.xpos[self.ids.bodies[body]].copy()

    def body_up(self, body: str) -> float:
        """z component of the body's z axis (1 = upright)."""
        return float(self.data.xmat[self.ids.bodies[body]][8])

    def finger_opening(self) -> float:
        """Distance between the two fingers (m): 0.08 fully open, 0 closed on nothing."""
        return self.q(FINGER_JOINTS[0]) + self.q(FINGER_JOINTS[1])

    def hand_home(self) -> bool:
        return float(np.linalg.norm(self.tcp() - self.home)) <= HOME_RADIUS

    def finger_forces(self) -> tuple[float, float]:
        """Per finger: sum of contact normal forces / (weight of the touched body), clipped to [0, 1]."""
        import mujoco

        m, d = self.model, self.data
        out = [0.0, 0.0]
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            for k, fb in enumerate(self._finger_bodies):
                if fb in (b1, b2):
                    other = b2 if b1 == fb else b1
                    if other in self._finger_bodies:
                        continue
                    mujoco.mj_contactForce(m, d, i, f6)
                    mass = float(m.body_subtreemass[other]) if other != 0 else 1.0
                    out[k] += abs(f6[0]) / (max(mass, 1e-3) * 9.81)
        return min(out[0], 1.0), min(out[1], 1.0)

    # --- goal predicates (physical tests) ------------------------------------------------------------------
    def lid_on_target(self) -> bool:
        lid, tgt = self.body_pos("lid"), self.point("unbox_target")
        inside = np.all(np.abs(lid[:2] - tgt[:2]) <= UNBOX_HALF)
        return bool(inside and lid[2] < tgt[2] + 0.015 and self.body_up("lid") > 0.95)

    def rack_on_target(self) -> bool:
        rack, tgt = self.point("rack"), self.point("rack_target")
        on_top = abs(rack[2] - (CABINET_TOP_Z + RACK_HALF[2])) < 0.006
        return bool(on_top and np.linalg.norm(rack[:2] - tgt[:2]) < 0.025 and self.body_up("rack") > 0.98)

    def vial_bottom(self) -> np.ndarray:
        """The centre of the vial's bottom face (world frame): its site minus half its length along its own axis."""
        axis = self.data.xmat[self.ids.bodies["vial"]].reshape(3, 3)[:, 2]
        return self.point("vial") - VIAL_HALF_LEN * axis

    def vial_in_rack(self, up_min: float = VIAL_UP_MIN, xy_tol: float = 0.008, z_tol: float = 0.005) -> bool:
        """The vial stands in one of the rack's holes with its bottom on the hole's bottom (it may lean); the
        defaults are pick_insert's goal."""
        if self.body_up("vial") < up_min:
            return False
        bottom = self.vial_bottom()
        for h in RACK_HOLES:
            hole = self.data.site_xpos[self.ids.sites[h]]
            if np.linalg.norm(bottom[:2] - hole[:2]) < xy_tol and abs(bottom[2] - hole[2]) < z_tol:
                return True
        return False

    def rack_on_belt(self) -> bool:
        rack = self.point("rack")
        belt_y_max = BELT_Y_MAX - self.q("belt_slide")
        on_z = abs(rack[2] - (BELT_TOP_Z + RACK_HALF[2])) < 0.006
        across = abs(rack[0] - BELT_X) + RACK_HALF[0] <= BELT_HALF_X
        return bool(on_z and across and rack[1] + RACK_HALF[1] < belt_y_max and self.body_up("rack") > 0.98)

    def rack_at_conveyor_end(self) -> bool:
        """The rack lies wholly on the belt, within 5 % of the conveyor's length of its end (along the belt)."""
        return (self.rack_on_belt()
                and abs(float(self.point("rack")[1] - self.point("conveyor_end")[1])) <= PUSH_TOLERANCE)

    def update_button_latch(self) -> bool:
        """Latch the button (and start the belt) once it has travelled >= 80 %; returns the latch."""
        if not self.button_latched and self.button_travel() >= BUTTON_LATCH_FRACTION:
            self.button_latched = True
        return self.button_latched

    # --- the skills' goals and progress (their table: lerobot_roman.env.skills) -------------------------------
    def goal(self, skill: str) -> bool:
        """Whether ``skill``'s goal holds in the current state."""
        return skill_def(skill).goal(self)

    def progress(self, skill: str, ref: dict[str, float]) -> float:
        """Shaping progress in [0, 1] towards ``skill``'s goal (``ref`` holds initial distances)."""
        return skill_def(skill).progress(self, ref)

    def progress_points(self, skill: str) -> tuple[np.ndarray, np.ndarray]:
        """The object and goal points of a skill whose goal puts an object at a point (``OBJECT_GOAL_SKILLS``)."""
        return skill_def(skill).carry_points(self)

    # --- stage starts ---------------------------------------------------------------------------------------
    def _set_free(self, joint: str, pos, yaw: float = 0.0) -> None:
        a = self.ids.qpos[joint]
        self.data.qpos[a : a + 3] = pos
        self.data.qpos[a + 3 : a + 7] = _yaw_quat(yaw)
        d = self.ids.dof[joint]
        self.data.qvel[d : d + 6] = 0.0

    def layout(self, first_skill: str, rng: np.random.Generator) -> None:
        """Lay the fixtures out as the stages before ``first_skill`` would have left them (randomised).

        Mirrors the paper's scenario starts: S_k starts where skill ``SKILLS[7 - k]`` starts.
        """
        k = SKILLS.index(first_skill)
        done = set(SKILLS[:k])
        u = rng.uniform
        qa = self.ids.qpos
        # drawer (carries the lid and the vial while they are in it)
        drawer = DRAWER_TRAVEL * (u(0.90, 1.0) if "pull_open" in done else u(0.0, 0.25))
        self.data.qpos[qa["drawer_slide"]] = drawer
        shift = np.array([-drawer, 0.0, 0.0])
        # lid
        if "pick_drop" in done:
            tgt = self.model.site_pos[self.ids.sites["unbox_target"]]
            self._set_free("lid_free", [tgt[0] + u(-0.02, 0.02), tgt[1] + u(-0.02, 0.02), tgt[2] + 0.0045 + 0.0005],
                           u(-0.2, 0.2))
        else:
            self._set_free("lid_free", self.lid_rest + shift)
        # door: past 90 deg gravity holds it against its 120 deg stop
        self.data.qpos[qa["door_hinge"]] = DOOR_TRAVEL if "rotate_open" in done else 0.0
        # rack
        if "push" in done:
            end = self.model.site_pos[self.ids.sites["conveyor_end"]]
            rack = np.array([end[0] + u(-0.008, 0.008), end[1] + u(-0.008, 0.008), BELT_TOP_Z + RACK_HALF[2] + 0.0005])
            yaw = u(-0.05, 0.05)
        elif "pick_place" in done:
            tgt = self.model.site_pos[self.ids.sites["rack_target"]]
            rack = np.array([tgt[0] + u(-0.012, 0.012), tgt[1] + u(-0.012, 0.012),
                             CABINET_TOP_Z + RACK_HALF[2] + 0.0005])
            yaw = u(-0.05, 0.05)
        else:
            rack = self.rack_rest + np.array([u(-0.02, 0.02), u(-0.008, 0.008), 0.0005])
            yaw = u(-0.05, 0.05)
        self._set_free("rack_free", rack, yaw)
        # vial
        if "pick_insert" in done:
            # the vial stands in the centre hole, where pick_insert puts it (the hole sites sit RACK_HOLE_DEPTH
            # below the rack site, the centre one under it)
            vial = rack + np.array([0.0, 0.0, -RACK_HOLE_DEPTH + VIAL_HALF_LEN + 0.0005])
            self._set_free("vial_free", vial)
        else:
            self._set_free("vial_free", self.vial_rest + shift + np.array([0, 0, 0.0005]))
        self.data.qpos[qa["belt_slide"]] = 0.0
        self.data.qpos[qa["button_slide"]] = 0.0
        self.button_latched = False
