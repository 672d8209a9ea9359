"""Cartesian end-effector control of the Panda: the 4-D ROMAN action -> joint position targets.

Per decision (10 Hz by default):

1. ``target += v * dt`` with ``v = a[:3] * MAX_SPEED`` (the paper's top speed, ~0.13 m/s), clipped to within
   ``ANTI_WINDUP`` of the measured tool-centre point (so a blocked hand cannot build up an unbounded target) and
   to the workspace box;
2. damped-least-squares IK (``IK_ITERS`` iterations on a kinematic copy, seeded from the previous joint target so
   gravity sag cannot ratchet) for the target position and the fixed top-down orientation, with a weak null-space
   pull towards the ready posture;
3. the joint targets go to the Panda's force-limited position actuators (forces stay bounded by the actuator limits,
   unlike a mocap weld), with a velocity feed-forward term that cancels the joint-damping lag. Gravity is compensated
   on every arm body (``gravcomp``) in the model.

The gripper follows the paper's latched dead zone: close if ``a[3] <= -0.9``, open if ``a[3] >= +0.9``, else hold.
"""

from __future__ import annotations

import numpy as np

from lerobot_roman.spec import GRIPPER_CLOSE_BELOW, GRIPPER_OPEN_ABOVE

MAX_SPEED = 0.13  # m/s per axis at |a| = 1
ANTI_WINDUP = 0.03  # m
IK_DAMPING = 0.02
IK_ITERS = 2
NULLSPACE_GAIN = 0.2
# Top-down tool orientation: tcp site z axis points down, its y axis (the finger travel) along world -y.
R_TOPDOWN = np.diag([1.0, -1.0, -1.0])
READY_Q = np.array([0.0, -0.211, 0.0, -2.478, 0.0, 0.698, 0.0])
ARM_JOINTS = tuple(f"robot:panda0_joint{i}" for i in range(1, 8))
FINGER_OPEN = 0.04
FINGER_CLOSED = 0.0
# Reachable box for the tool-centre point (targets are clipped into it).
WORKSPACE_LOW = np.array([0.04, -0.50, 0.015])
WORKSPACE_HIGH = np.array([0.62, 0.55, 0.60])


def latch_gripper(closed: bool, signal: float) -> bool:
    """The paper's latched dead zone: returns the new ``closed`` state."""
    if signal <= GRIPPER_CLOSE_BELOW:
        return True
    if signal >= GRIPPER_OPEN_ABOVE:
        return False
    return closed


class EEController:
    """Integrated-target DLS IK controller writing the Panda's position actuators."""

    def __init__(self, model, data, control_dt: float):
        import mujoco

        self._mj = mujoco
        self.model = model
        self.data = data
        self.control_dt = control_dt
        self.kin = mujoco.MjData(model)  # kinematic scratch copy for IK
        self.tcp_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ARM_JOINTS]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jids])
        self.dadr = np.array([model.jnt_dofadr[j] for j in jids])
        self.q_low = model.jnt_range[jids, 0].copy()
        self.q_high = model.jnt_range[jids, 1].copy()
        self.kp = model.actuator_gainprm[:7, 0].copy()
        self.damping = model.dof_damping[self.dadr].copy()
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._jac6 = np.zeros((6, 7))
        self._err6 = np.zeros(6)
        self._damp6 = (IK_DAMPING**2) * np.eye(6)
        self.target = np.zeros(3)
        self.q_cmd = READY_Q.copy()
        self.gripper_closed = False

    # -------------------------------------------------------------------------------------------------------
    def tcp_pos(self, data=None) -> np.ndarray:
        return (self.data if data is None else data).site_xpos[self.tcp_id].copy()

    def solve_ik(self, pos: np.ndarray, q_seed: np.ndarray, iters: int = IK_ITERS) -> np.ndarray:
        """DLS IK for the tcp site at ``pos`` with the top-down orientation; returns 7 joint angles.

        ``dq = J^T (J J^T + l^2 I)^-1 (e - J n) + n`` with ``n`` a weak pull to the ready posture (its null-space part).
        """
        mj, m, k = self._mj, self.model, self.kin
        q = q_seed.copy()
        jac = self._jac6
        err = self._err6
        for _ in range(iters):
            k.qpos[self.qadr] = q
            mj.mj_kinematics(m, k)
            mj.mj_comPos(m, k)
            mj.mj_jacSite(m, k, self._jacp, self._jacr, self.tcp_id)
            jac[:3] = self._jacp[:, self.dadr]
            jac[3:] = self._jacr[:, self.dadr]
            err[:3] = pos - k.site_xpos[self.tcp_id]
            r = R_TOPDOWN @ k.site_xmat[self.tcp_id].reshape(3, 3).T
            err[3], err[4], err[5] = 0.5 * (r[2, 1] - r[1, 2]), 0.5 * (r[0, 2] - r[2, 0]), 0.5 * (r[1, 0] - r[0, 1])
            n = NULLSPACE_GAIN * (READY_Q - q)
            dq = n + jac.T @ np.linalg.solve(jac @ jac.T + self._damp6, err - jac @ n)
            np.clip(q + dq, self.q_low, self.q_high, out=q)
        return q

    def reset_to(self, tcp_pos: np.ndarray, iters: int = 60) -> float:
        """Put the arm (qpos, ctrl, target) at ``tcp_pos`` with the top-down orientation. Returns the IK error (m)."""
        q = self.solve_ik(np.asarray(tcp_pos, dtype=float), READY_Q, iters=iters)
        self.data.qpos[self.qadr] = q
        self.data.qvel[self.dadr] = 0.0
        self.data.ctrl[:7] = q
        self.q_cmd = q.copy()
        self.kin.qpos[self.qadr] = q
        self._mj.mj_kinematics(self.model, self.kin)
        self.target = self.kin.site_xpos[self.tcp_id].copy()
        return float(np.linalg.norm(self.target - tcp_pos))

    def set_gripper(self, closed: bool) -> None:
        self.gripper_closed = bool(closed)
        self.data.ctrl[7:9] = FINGER_CLOSED if closed else FINGER_OPEN

    def apply(self, action: np.ndarray) -> None:
        """Turn one 4-D action into actuator commands held for the next decision."""
        v = np.clip(action[:3], -1.0, 1.0) * MAX_SPEED
        tcp = self.tcp_pos()
        target = self.target + v * self.control_dt
        target = np.clip(target, tcp - ANTI_WINDUP, tcp + ANTI_WINDUP)
        self.target = np.clip(target, WORKSPACE_LOW, WORKSPACE_HIGH)
        q_prev = self.q_cmd
        self.q_cmd = self.solve_ik(self.target, q_prev)
        qdot = (self.q_cmd - q_prev) / self.control_dt
        self.data.ctrl[:7] = self.q_cmd + (self.damping / self.kp) * qdot
        self.set_gripper(latch_gripper(self.gripper_closed, float(action[3])))
