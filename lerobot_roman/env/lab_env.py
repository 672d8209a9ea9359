"""``RomanLabEnv``: the ROMAN medical lab with a MuJoCo Franka Panda.

## Description
A Franka Panda (gymnasium-robotics' ``kitchen_franka`` model) works in a small medical lab: a drawer holding a
box (free lid, vial inside), an unbox target pad, a low cabinet whose compartment is closed by a hinged door and
holds a rack with three holes, a rack target on the cabinet top, a conveyor and a spring-loaded push button that
starts it. The seven skills of ``lerobot_roman.spec.SKILLS`` chain into the full task (scenario ``S7``)::

    pull_open -> pick_drop -> rotate_open -> pick_place -> pick_insert -> push -> push_button

``task`` selects one skill (its start is the state the previous stage leaves), a scenario ``S1``..``S7`` (S1 =
push_button only, each next one starts one stage earlier) or any contiguous chain (``"pick_insert->push"``).

## Action space
``Box(-1, 1, (4,), float32)``:

| index | name | meaning |
|---|---|---|
| 0-2 | ``ee_vel_cmd.{x,y,z}`` | tool-centre-point velocity command, x 0.13 m/s (world frame) |
| 3 | ``gripper_cmd`` | latched dead zone: close if <= -0.9, open if >= +0.9, else keep |

The velocity is integrated into a Cartesian target (anti-windup 3 cm, workspace box), solved by damped
least-squares IK with a fixed top-down orientation and tracked by the Panda's force-limited position actuators
(``lerobot_roman.env.controller``). Physics runs at 500 Hz, decisions at ``control_hz`` (10 Hz, the paper's).

## Observation space
``Dict(agent_pos=Box(9), environment_state=Box(29))`` (+ ``pixels={"top","side"}`` uint8 HWC with
``obs_type="pixels_state"``). LeRobot maps them to ``observation.state`` / ``observation.environment_state``.

| key | index | name | unit |
|---|---|---|---|
| agent_pos | 0-2 | ``ee_pos.{x,y,z}`` (site ``tcp``) | m |
| agent_pos | 3-5 | ``ee_vel.{x,y,z}`` (over the last decision) | m/s |
| agent_pos | 6-7 | ``finger_force.{left,right}``: contact normal force / weight of the touched body, in [0, 1] | - |
| agent_pos | 8 | ``gripper_closed`` (latched command) | 0/1 |
| environment_state | 0-26 | xyz of the nine points below (sites of the same names), + noise | m |
| environment_state | 27 | ``button_pressed`` (latched at >= 80 % travel) | 0/1 |
| environment_state | 28 | ``dist_home`` = clip(\\|ee_pos - home\\| / \\|ee_pos_0 - home\\|, 0, 1) | - |

The nine points, in order: ``drawer_handle, lid, unbox_target, door_handle, rack, rack_target, vial, conveyor_end,
button`` (:data:`lerobot_roman.spec.EXTERO_POINTS`).

Noise (``noise_cm``, the level L in cm) is drawn fresh for every coordinate at every decision and applied to the
exteroceptive positions only. ``noise_model="paper"`` (default) is the original code's model: a Gaussian with
sigma = L/3, clipped at +-L (measured on its demonstration files), so the paper's "0.5 cm" is sigma = 0.167 cm;
``noise_model="gaussian"`` is a plain Gaussian with sigma = L. ``noise_model="bias"`` draws the paper's noise once
per episode (after the layout, so a seed lays out the same scene under every model) and holds it: a constant
offset per coordinate, which is what a camera's pose estimate has (its error of a still point barely changes from
frame to frame), where the paper's model averages out over a few decisions. An optional 2nd-order Butterworth
low-pass filter (``lowpass_hz``) smooths them.

## Rewards
Per decision: the paper's small dense shaping (approach the skill's object, grip force while closed, progress towards
its goal, return home once the goal holds), and a sparse ``success_reward`` (1000) on success. For chains:
``0.001 * sum(stage progress)`` per decision plus the success reward. Each skill's object, goal and progress measure
are its entry in ``lerobot_roman.env.skills``.

## Starting state
Fixtures laid out as the previous stages would leave them, randomised as in the paper (drawer 0-25 % open for
pull_open, 90-100 % after it, lid / rack / vial positions jittered by 1-2 cm, ...). The hand starts at
home + U(+-0.3, +-0.3, +-0.2) m, redrawn (at most ``HAND_START_TRIES`` times, then home) until it lies in the start
box, and the whole start is laid out again (at most ``MAX_RESET_TRIES`` times, then ``reset`` raises a RuntimeError
naming the task and seed) until the hand reaches it and the physics settles.

## Episode end
``terminated`` on success (goal holds and the hand is within 8 cm of home; for chains every stage has been
completed and what it left still holds), when the hand is more than 0.8 m from home, or on physics instability
(``info["physics_unstable"]``; MuJoCo's own warning goes to the ``lerobot_roman.env.mujoco`` logger, not to a
``MUJOCO_LOG.TXT``). Truncation by the ``max_episode_steps`` of the registration (TimeLimit).

``info``: ``is_success``, ``stages`` ({skill: completed}), ``stage`` (index of the first open stage),
``physics_unstable``.

## Version history
* v0: initial release.
* v2: the paper's noise model is the default (``noise_model="paper"``: sigma = L/3 clipped at +-L; v1's plain
  sigma = L is ``noise_model="gaussian"``); push's goal is the paper's: the rack wholly on the belt, within 5 % of
  the conveyor's length (1.5 cm) of its end along the belt (v1: within 2 cm of it in x-y); a vial standing in its
  hole counts while it leans against the hole's wall (up-axis >= 0.9; the centre of its bottom face within 8 mm of
  the hole's axis and 5 mm of its bottom; v1: up-axis >= 0.97 and its centre within 6 mm, 4 mm), as it does riding
  the belt; a start after pick_insert has the vial in
  the rack's centre hole, where pick_insert puts it (v1: a random hole, which no demonstration of the later stages
  ever shows); the reset's retry loop is bounded.
* v1: the divergence radius is 0.8 m (was 0.6 m). pull_open and pick_insert take the hand 0.594 m from home
  (scripted demonstrator), pick_drop 0.569 m, so v0 ended many nearly correct episodes as "diverged", often
  right after the goal was reached. Nothing else changed: a v0 episode that never took the hand beyond 0.6 m is
  the same on v1, step for step.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from lerobot_roman import spec
from lerobot_roman.env.controller import EEController
from lerobot_roman.env.scene import BELT_SPEED
from lerobot_roman.env.skills import SKILL_DEFS

PHYSICS_DT = 0.002
SUCCESS_REWARD = 1000.0
DIVERGE_DIST = 0.8  # m from home ends the episode (the paper: 1.5 m); the tasks themselves reach 0.59 m, see v1
HAND_START_RANGE = (0.3, 0.3, 0.2)  # +- around home (x, y, z); the paper's (0.3, 0.3 horizontal, 0.2 vertical)
HAND_START_LOW = np.array([0.15, -0.40, 0.26])
HAND_START_HIGH = np.array([0.60, 0.45, 0.50])
IMAGE_SIZE = (128, 128)
HAND_START_TRIES = 100  # draws of the hand's start before it starts at home
MAX_RESET_TRIES = 50  # layouts of a start before reset gives up


def observation_noise(rng: np.random.Generator, level_m: float, model: str, shape) -> np.ndarray:
    """Exteroceptive noise at ``level_m``: ``"paper"``, the original code's model (a Gaussian with sigma = L/3, clipped
    at +-L, measured on its demonstration files); ``"gaussian"``, a plain Gaussian with sigma = L."""
    if model == "paper":
        return np.clip(rng.normal(0.0, level_m / 3.0, size=shape), -level_m, level_m)
    return rng.normal(0.0, level_m, size=shape)


def _sleep_flag():
    import mujoco

    return int(getattr(mujoco.mjtEnableBit, "mjENBL_SLEEP", 0))


def _bounds(names) -> tuple[np.ndarray, np.ndarray]:
    """Observation bounds per named dimension: positions in m, velocities in m/s, forces/flags in [0, 1]."""
    low, high = [], []
    for n in names:
        if n.startswith("ee_vel"):
            lo, hi = -5.0, 5.0
        elif n.startswith(("finger_force", "gripper_closed", "button_pressed", "dist_home")):
            lo, hi = 0.0, 1.0
        else:  # positions (noise included) stay well inside +-3 m of the robot
            lo, hi = -3.0, 3.0
        low.append(lo)
        high.append(hi)
    return np.array(low, np.float32), np.array(high, np.float32)


class ButterworthLowPass:
    """2nd-order Butterworth low-pass (bilinear biquad, as in the original ROMAN code), per channel."""

    def __init__(self, cutoff_hz: float, sample_hz: float, n: int):
        c = 1.0 / np.tan(np.pi * cutoff_hz / sample_hz)
        r = np.sqrt(2.0)
        self.a1 = 1.0 / (1.0 + r * c + c * c)
        self.a2, self.a3 = 2 * self.a1, self.a1
        self.b1 = 2.0 * (1.0 - c * c) * self.a1
        self.b2 = (1.0 - r * c + c * c) * self.a1
        self.x = np.zeros((2, n))
        self.y = np.zeros((2, n))
        self.primed = False

    def reset(self) -> None:
        self.primed = False

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if not self.primed:
            self.x[:] = x
            self.y[:] = x
            self.primed = True
            return x.copy()
        y = self.a1 * x + self.a2 * self.x[0] + self.a3 * self.x[1] - self.b1 * self.y[0] - self.b2 * self.y[1]
        self.x[1], self.x[0] = self.x[0], x
        self.y[1], self.y[0] = self.y[0], y
        return y


class RomanLabEnv(gym.Env, EzPickle):
    """The ROMAN medical lab (see the module docstring for the full reference)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str = "S7",
        noise_cm: float = 0.0,
        control_hz: int = 10,
        obs_type: str = "state",
        render_mode: str | None = None,
        render_camera: str = "both",
        image_size: tuple[int, int] = IMAGE_SIZE,
        lowpass_hz: float | None = None,
        success_reward: float = SUCCESS_REWARD,
        render_quality: str = "fast",
        noise_model: str = "paper",
        exteroception: str = "state",
        vision_checkpoint: str | None = None,
        vision_unseen: str = "prior",
        vision_rules: tuple[str, ...] = (),
    ):
        EzPickle.__init__(self, task, noise_cm, control_hz, obs_type, render_mode, render_camera, image_size,
                          lowpass_hz, success_reward, render_quality, noise_model, exteroception, vision_checkpoint,
                          vision_unseen, vision_rules)
        self.task_spec = spec.resolve_task(task)
        if not isinstance(noise_cm, (int, float)) or not np.isfinite(noise_cm) or noise_cm < 0:
            raise ValueError(f"noise_cm must be a finite number >= 0 (the paper sweeps 0-2.5 cm), got {noise_cm!r}")
        if noise_model not in spec.NOISE_MODELS:
            raise ValueError(f"noise_model must be {spec.noise_model_choices()}, got {noise_model!r}")
        if obs_type not in ("state", "pixels_state"):
            raise ValueError(f"obs_type must be 'state' or 'pixels_state', got {obs_type!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if render_camera not in ("top", "side", "both"):
            raise ValueError(f"render_camera must be 'top', 'side' or 'both', got {render_camera!r}")
        if render_quality not in ("fast", "full"):
            raise ValueError(f"render_quality must be 'fast' or 'full', got {render_quality!r}")
        if int(control_hz) <= 0 or round(1.0 / PHYSICS_DT) % int(control_hz) != 0:
            raise ValueError(f"control_hz must divide the 500 Hz physics rate (e.g. 5, 10, 20, 25, 50), "
                             f"got {control_hz!r}")
        if exteroception not in ("state", "vision"):
            raise ValueError(f"exteroception must be 'state' (the simulator's positions + noise) or 'vision' (the "
                             f"pose estimator on the cameras' frames), got {exteroception!r}")
        if exteroception == "vision" and not vision_checkpoint:
            raise ValueError("exteroception='vision' needs vision_checkpoint=<a `lerobot-roman vision-train` "
                             "checkpoint folder>")
        if vision_unseen not in spec.VISION_UNSEEN:
            raise ValueError(f"vision_unseen must be {spec.vision_unseen_choices()} (what a point no camera has "
                             f"counted yet takes), got {vision_unseen!r}")
        vision_rules = spec.check_vision_rules(vision_rules)
        if vision_rules and exteroception != "vision":
            raise ValueError(f"vision_rules {list(vision_rules)} are the vision observer's: they need "
                             f"exteroception='vision'")
        if exteroception == "vision" and noise_cm:
            raise ValueError(f"exteroception='vision' takes its positions from the pose estimator, which is the "
                             f"noise; noise_cm must be 0, got {noise_cm!r}")
        if lowpass_hz is not None and not (0 < lowpass_hz < control_hz / 2):
            raise ValueError(f"lowpass_hz must be in (0, control_hz/2) = (0, {control_hz / 2}), got {lowpass_hz!r}")

        self.task = self.task_spec.name
        self.task_description = self.task_spec.description
        self.chain = self.task_spec.chain
        self.noise_m = float(noise_cm) / 100.0  # the level: paper's L, or plain sigma
        self.noise_model = noise_model
        self._bias: np.ndarray | None = None  # noise_model="bias": this episode's offset (3P,), drawn at reset
        self.control_hz = int(control_hz)
        self.control_dt = 1.0 / self.control_hz
        self.n_substeps = int(round(self.control_dt / PHYSICS_DT))
        self.obs_type = obs_type
        self.render_mode = render_mode
        self.render_camera = render_camera
        self.image_size = tuple(int(s) for s in image_size)
        self.success_reward = float(success_reward)
        self.render_quality = render_quality
        self.metadata = {**self.metadata, "render_fps": self.control_hz}

        self._initialize_simulation()
        self._noisy_idx = np.array(spec.obs_indices(spec.NOISY_EXTERO, spec.EXTERO_NAMES))
        self._lowpass = ButterworthLowPass(lowpass_hz, self.control_hz, len(self._noisy_idx)) if lowpass_hz else None
        self._renderers: dict = {}
        self._frames: dict | None = None  # this observation's frames, while it is being made
        self.exteroception = exteroception
        self.vision = None
        if exteroception == "vision":  # loaded now: a missing or mismatched checkpoint fails before any episode
            from lerobot_roman.vision.observer import VisionObserver

            self.vision = VisionObserver.from_checkpoint(vision_checkpoint, unseen=vision_unseen,
                                                         **{r: True for r in vision_rules})

        obs_spaces = {
            "agent_pos": spaces.Box(*_bounds(spec.PROPRIO_NAMES), dtype=np.float32),
            "environment_state": spaces.Box(*_bounds(spec.EXTERO_NAMES), dtype=np.float32),
        }
        if obs_type == "pixels_state":
            h, w = self.image_size
            obs_spaces["pixels"] = spaces.Dict(
                {cam: spaces.Box(0, 255, (h, w, 3), np.uint8) for cam in ("top", "side")}
            )
        self.observation_space = spaces.Dict(obs_spaces)
        self.action_space = spaces.Box(-1.0, 1.0, (spec.ACTION_DIM,), np.float32)

    # ------------------------------------------------------------------------------------------------ setup
    def _initialize_simulation(self) -> None:
        import mujoco

        from lerobot_roman.env.assets import load_lab_model
        from lerobot_roman.env.mujoco_log import route_mujoco_warnings
        from lerobot_roman.env.scene import LabScene

        route_mujoco_warnings()  # log lines, not a MUJOCO_LOG.TXT in the working folder
        self._mj = mujoco
        self.model = load_lab_model()
        self.model.opt.enableflags |= _sleep_flag()
        self.data = mujoco.MjData(self.model)
        self.scene = LabScene(self.model, self.data)
        self.controller = EEController(self.model, self.data, self.control_dt)
        self._belt_act = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, "belt_drive")
        self._mj_state_spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
        self._mj_state_size = mujoco.mj_stateSize(self.model, self._mj_state_spec)
        self.sim_state_size = self._mj_state_size + 3 + 7 + 2  # see get_sim_state

    # ------------------------------------------------------------------------------------------------ reset
    def _sample_hand_start(self) -> np.ndarray:
        home = self.scene.home
        rng = np.asarray(HAND_START_RANGE)
        for _ in range(HAND_START_TRIES):
            p = home + self.np_random.uniform(-rng, rng)
            if np.all(p >= HAND_START_LOW) and np.all(p <= HAND_START_HIGH):
                return p
        return home.copy()

    def _reset_sim(self) -> bool:
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        start = self._sample_hand_start()
        if self.controller.reset_to(start) > 0.005:
            return False
        self.controller.set_gripper(False)
        self.data.ctrl[self._belt_act] = 0.0
        self.scene.layout(self.chain[0], self.np_random)
        mj.mj_forward(m, d)
        # let the fingers open and resting objects settle before the first decision
        mj.mj_step(m, d, nstep=self.n_substeps)
        return bool(np.all(np.isfinite(d.qpos)))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        for _ in range(MAX_RESET_TRIES):
            if self._reset_sim():
                break
        else:  # never seen: every start the lab samples is reachable and settles
            raise RuntimeError(f"the lab could not lay out a valid start for {self.task!r} in {MAX_RESET_TRIES} tries "
                               f"(seed {seed}); this is a bug, please report it with the seed")
        self._steps = 0
        self._prev_tcp = self.scene.tcp()
        self._stages = {s: False for s in self.chain}
        self._update_stages()
        self._d_home0 = max(float(np.linalg.norm(self._prev_tcp - self.scene.home)), 0.05)
        self._ref = {}
        for s in self.chain:
            if SKILL_DEFS[s].carry is not None:
                obj, goal = SKILL_DEFS[s].carry_points(self.scene)
                self._ref[s] = float(np.linalg.norm(obj - goal))
        if self._lowpass is not None:
            self._lowpass.reset()
        if self.vision is not None:
            self.vision.reset()
        self._bias = (observation_noise(self.np_random, self.noise_m, "paper", (3 * len(spec.EXTERO_POINTS),))
                      if self.noise_model == "bias" and self.noise_m > 0 else None)
        obs = self._get_obs()
        return obs, self._get_info(False)

    # ------------------------------------------------------------------------------------------------ step
    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (spec.ACTION_DIM,):
            raise ValueError(
                f"action must have shape ({spec.ACTION_DIM},) = {spec.ACTION_NAMES}, got shape {action.shape}"
            )
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action contains NaN or inf: {action.tolist()}; actions must be finite in [-1, 1]")
        action = np.clip(action, -1.0, 1.0)
        self._prev_tcp = self.scene.tcp()
        self.controller.apply(action)
        unstable = not self._mujoco_step()
        self._steps += 1
        obs = self._get_obs()
        if unstable:
            return obs, 0.0, True, False, self._get_info(False, unstable=True)
        self._update_stages()
        success = self._is_success()
        reward = self.compute_reward(success)
        diverged = float(np.linalg.norm(self.scene.tcp() - self.scene.home)) > DIVERGE_DIST
        terminated = bool(success or diverged)
        info = self._get_info(success)
        if self.render_mode == "human":  # pragma: no cover - not offered
            self.render()
        return obs, reward, terminated, False, info

    def _mujoco_step(self) -> bool:
        """Advance one decision (n_substeps physics steps); the button latch is checked 5x per decision."""
        mj, m, d = self._mj, self.model, self.data
        bad = int(mj.mjtWarning.mjWARN_BADQACC)
        n_bad = d.warning[bad].number  # MuJoCo resets the data itself when the accelerations blow up
        chunk = max(1, self.n_substeps // 5)
        done = 0
        while done < self.n_substeps:
            n = min(chunk, self.n_substeps - done)
            mj.mj_step(m, d, nstep=n)
            done += n
            if self.scene.update_button_latch() and d.ctrl[self._belt_act] == 0.0:
                d.ctrl[self._belt_act] = BELT_SPEED  # the latched button starts the conveyor (never sleeps: actuated)
        mj.mj_forward(m, d)  # observations read the state at the end of the decision, not one substep before
        return bool(d.warning[bad].number == n_bad and np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
                    and np.max(np.abs(d.qvel)) < 1e3)

    # ------------------------------------------------------------------------------------------------ obs
    def _proprio(self) -> np.ndarray:
        tcp = self.scene.tcp()
        vel = (tcp - self._prev_tcp) / self.control_dt
        fl, fr = self.scene.finger_forces()
        return np.concatenate([tcp, vel, [fl, fr, float(self.controller.gripper_closed)]])

    def _extero(self, noisy: bool = True, proprio: np.ndarray | None = None) -> np.ndarray:
        """The exteroceptive vector: noisy (or through the vision system) for the policy, else the simulator's;
        ``proprio`` (this decision's :meth:`_proprio`) lets the vision system move a held object with the hand."""
        tcp = self.scene.tcp()
        pts = self.scene.points()
        if noisy and self.vision is not None:  # the pose estimator on this decision's frames
            size = self.vision.image_size
            pts, self._vision_seen = self.vision({c: self._render_camera(c, size) for c in self.vision.cameras},
                                                 hand=proprio)
        elif noisy and self._bias is not None:  # noise_model="bias": the episode's offset, held
            pts = pts + self._bias
        elif noisy and self.noise_m > 0:
            pts = pts + observation_noise(self.np_random, self.noise_m, self.noise_model, pts.shape)
        if noisy and self._lowpass is not None:
            pts = self._lowpass(pts)
        d_home = float(np.clip(np.linalg.norm(tcp - self.scene.home) / self._d_home0, 0.0, 1.0))
        return np.concatenate([pts, [float(self.scene.button_latched), d_home]])

    def _get_obs(self) -> dict:
        self._frames = {}  # (one render per camera and size per observation: vision and pixels share them)
        try:
            proprio = self._proprio()
            obs = {
                "agent_pos": proprio.astype(np.float32),
                "environment_state": self._extero(proprio=proprio).astype(np.float32),
            }
            if self.obs_type == "pixels_state":
                obs["pixels"] = {cam: self._render_camera(cam) for cam in ("top", "side")}
        finally:
            self._frames = None
        return obs

    def true_environment_state(self) -> np.ndarray:
        """The exteroceptive vector without noise (for analysis; never a policy input)."""
        return self._extero(noisy=False).astype(np.float32)

    # ------------------------------------------------------------------------------------------------ task
    def _update_stages(self) -> None:
        for s in self.chain:
            if not self._stages[s] and self.scene.goal(s):
                self._stages[s] = True

    def current_stage(self) -> int:
        """Index in the chain of the first stage not completed yet (len(chain) when all are)."""
        for i, s in enumerate(self.chain):
            if not self._stages[s]:
                return i
        return len(self.chain)

    def _final_state_holds(self) -> bool:
        sc = self.scene
        if len(self.chain) == 1:
            return sc.goal(self.chain[0])
        checks = [all(self._stages.values()), sc.goal(self.chain[-1])]
        checks += [SKILL_DEFS[s].kept(sc) for s in self.chain[:-1] if SKILL_DEFS[s].kept is not None]
        return all(checks)

    def _is_success(self) -> bool:
        return self._final_state_holds() and self.scene.hand_home()

    def compute_reward(self, success: bool) -> float:
        """Dense shaping per decision plus the sparse success reward (see the module docstring)."""
        if success:
            return self.success_reward
        sc = self.scene
        if len(self.chain) > 1:
            return 0.001 * sum(SKILL_DEFS[s].progress(sc, self._ref) for s in self.chain)
        skill = SKILL_DEFS[self.chain[0]]
        goal = skill.goal(sc)
        tcp = sc.tcp()
        d_home = float(np.clip(np.linalg.norm(tcp - sc.home) / self._d_home0, 0, 1))
        if goal:
            return 0.5 + 0.05 * (1.0 - d_home)
        d_obj = float(np.clip(np.linalg.norm(sc.point(skill.approach) - tcp) / 0.5, 0, 1))
        fl, fr = sc.finger_forces()
        grip = (fl + fr) if self.controller.gripper_closed else 0.0
        return 0.05 * (1.0 - d_obj) + 0.05 * grip + 0.1 * skill.progress(sc, self._ref)

    def _get_info(self, success: bool, unstable: bool = False) -> dict:
        return {
            "is_success": bool(success),
            "stages": dict(self._stages),
            "stage": self.current_stage(),
            "physics_unstable": bool(unstable),
        }

    # ------------------------------------------------------------------------------------------------ state
    def get_sim_state(self) -> np.ndarray:
        """Full simulator state, float64: MuJoCo's integration state (time, qpos, qvel, act, warm start, ctrl, ...),
        the controller's Cartesian target and joint command, the gripper and button latches."""
        mj, c = self._mj, self.controller
        phys = np.empty(self._mj_state_size)
        mj.mj_getState(self.model, self.data, phys, self._mj_state_spec)
        return np.concatenate([phys, c.target, c.q_cmd, [float(c.gripper_closed), float(self.scene.button_latched)]])

    def set_sim_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_sim_state` (exact replays, Rerun views)."""
        mj, c = self._mj, self.controller
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (self.sim_state_size,):
            raise ValueError(f"sim_state must have shape ({self.sim_state_size},), got {state.shape}")
        n = self._mj_state_size
        mj.mj_setState(self.model, self.data, state[:n], self._mj_state_spec)
        c.target = state[n : n + 3].copy()
        c.q_cmd = state[n + 3 : n + 10].copy()
        c.gripper_closed = bool(state[n + 10])
        self.scene.button_latched = bool(state[n + 11])
        mj.mj_forward(self.model, self.data)
        self._prev_tcp = self.scene.tcp()

    def get_episode_state(self) -> dict:
        """Everything the rest of a running episode depends on: :meth:`get_sim_state`, the step count, the stage
        flags and progress references, the low-pass filter, the env's random generator (the observation noise)
        and, under ``noise_model="bias"``, the episode's held offset. :meth:`set_episode_state` continues the
        episode, on this env or a fresh one, bit for bit like each other (resumable training; it wakes bodies
        MuJoCo had put to sleep)."""
        lp = self._lowpass
        return {
            "sim": self.get_sim_state(),
            "steps": self._steps,
            "prev_tcp": self._prev_tcp.copy(),
            "stages": dict(self._stages),
            "d_home0": self._d_home0,
            "ref": dict(self._ref),
            "lowpass": None if lp is None else (lp.x.copy(), lp.y.copy(), lp.primed),
            "rng": self.np_random.bit_generator.state,
            "bias": None if self._bias is None else self._bias.copy(),
        }

    def set_episode_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_episode_state` (same task and settings)."""
        if set(state["stages"]) != set(self.chain):
            raise ValueError(f"the episode state is of a {list(state['stages'])} chain, this env runs {self.chain}")
        # MuJoCo's island sleeping is not part of its integration state, and how a restored tree wakes depends on
        # the data's previous sleep state: start from reset data (everything awake) so that a restore gives the
        # same result whatever this env did before (an uninterrupted run restores its own state the same way).
        self._mj.mj_resetData(self.model, self.data)
        self.set_sim_state(state["sim"])
        self._steps = int(state["steps"])
        self._prev_tcp = np.array(state["prev_tcp"], dtype=np.float64)
        self._stages = dict(state["stages"])
        self._d_home0 = float(state["d_home0"])
        self._ref = dict(state["ref"])
        if state["lowpass"] is not None and self._lowpass is not None:
            x, y, primed = state["lowpass"]
            self._lowpass.x[:], self._lowpass.y[:], self._lowpass.primed = x, y, bool(primed)
        self.np_random.bit_generator.state = state["rng"]
        self._bias = None if state.get("bias") is None else np.array(state["bias"], dtype=np.float64)

    # ------------------------------------------------------------------------------------------------ render
    def _renderer(self, size: tuple[int, int] | None = None):
        key = tuple(size or self.image_size)
        if key not in self._renderers:
            r = self._mj.Renderer(self.model, height=key[0], width=key[1])
            opt = self._mj.MjvOption()
            if self.render_quality == "fast":
                # hide the 100k-face visual meshes (group 0), draw the Panda's collision meshes (group 3) instead
                opt.geomgroup[:] = [0, 0, 1, 1, 0, 0]
            else:
                opt.geomgroup[:] = [1, 0, 1, 0, 0, 0]
            self._renderers[key] = (r, opt)
        return self._renderers[key]

    def _render_camera(self, cam: str, size: tuple[int, int] | None = None) -> np.ndarray:
        key = (cam, tuple(size or self.image_size))
        if self._frames is not None and key in self._frames:
            return self._frames[key]
        r, opt = self._renderer(size)
        r.update_scene(self.data, camera=cam, scene_option=opt)
        frame = r.render().copy()
        if self._frames is not None:
            self._frames[key] = frame
        return frame

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self.render_camera == "both":
            return np.concatenate([self._render_camera("top"), self._render_camera("side")], axis=1)
        return self._render_camera(self.render_camera)

    def close(self):
        for r, _ in self._renderers.values():
            r.close()
        self._renderers = {}
