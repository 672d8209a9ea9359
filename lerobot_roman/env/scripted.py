"""The scripted demonstrator: one privileged controller per skill, and a scenario sequencer.

A :class:`SkillScript` acts through the same 4-D action interface as a policy and sees the same (noisy)
observation vector; it never sets simulator state. It is "privileged" only in knowing the lab's fixed geometry (the
door hinge, the drawer travel, home) and, for retries, whether its goal holds. Noise is handled as a person would:
positions of objects that are at rest are averaged over the decisions they have been observed (so σ = 0.5 cm
becomes ~1 mm after a second); a held object is assumed to sit between the fingers.

Each script is a generator of waypoints executed by a proportional Cartesian controller, with small human-like
variation drawn from its own random generator (speed, dwell times, grasp heights within their safe margins).

:class:`ScenarioSequencer` plays the paper's operator for the gating network's demonstrations: it activates the
skill of the first unfinished stage, lets it finish (goal reached and hand back home), then moves to the next one,
and reports the one-hot expert weights it chose.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from lerobot_roman import spec
from lerobot_roman.env.controller import MAX_SPEED
from lerobot_roman.env.scene import DRAWER_TRAVEL

_P = {n: i for i, n in enumerate(spec.PROPRIO_NAMES)}
_E = {n: i for i, n in enumerate(spec.EXTERO_NAMES)}

HOME = np.array([0.36, 0.0, 0.30])  # mirrors the "home" site (a test checks)
DOOR_HINGE_YZ = np.array([0.30, 0.0825])  # door hinge axis position in the y-z plane (runs along x)
DRAWER_CLOSED_HANDLE_X = 0.295
SAFE_Z = 0.33  # travel height: fingertips (3.4 cm below the tcp) clear every fixture, the drawer handle included
GAIN = 4.0  # 1/s, proportional gain of the Cartesian waypoint follower

OPEN, CLOSE, HOLD = 1.0, -1.0, 0.0


class Obs:
    """Named view of one observation dict (``agent_pos``, ``environment_state``)."""

    def __init__(self, obs: dict):
        self.a = np.asarray(obs["agent_pos"], dtype=np.float64)
        self.e = np.asarray(obs["environment_state"], dtype=np.float64)

    @property
    def tcp(self) -> np.ndarray:
        return self.a[0:3]

    @property
    def vel(self) -> np.ndarray:
        return self.a[3:6]

    @property
    def force(self) -> float:
        return float(self.a[_P["finger_force.left"]] + self.a[_P["finger_force.right"]])

    @property
    def closed(self) -> bool:
        return self.a[_P["gripper_closed"]] > 0.5

    @property
    def button_pressed(self) -> bool:
        return self.e[_E["button_pressed"]] > 0.5

    def point(self, name: str) -> np.ndarray:
        i = _E[f"{name}.x"]
        return self.e[i : i + 3]


class Estimate:
    """Running mean of an observed point while it is at rest (reset when it is expected to move)."""

    def __init__(self, name: str):
        self.name, self.sum, self.n = name, np.zeros(3), 0

    def update(self, obs: Obs) -> None:
        self.sum += obs.point(self.name)
        self.n += 1

    def reset(self) -> None:
        self.sum[:], self.n = 0.0, 0

    def __call__(self) -> np.ndarray:
        return self.sum / max(self.n, 1)


class SkillScript:
    """Scripted controller for one skill; call :meth:`act` once per decision."""

    def __init__(self, skill: str, rng: np.random.Generator | None = None,
                 goal_fn: Callable[[], bool] | None = None, max_retries: int = 3):
        if skill not in spec.SKILL_OBS:
            raise ValueError(f"unknown skill {skill!r}; valid: {', '.join(spec.SKILLS)}")
        self.skill = skill
        self.rng = rng if rng is not None else np.random.default_rng()
        self.goal_fn = goal_fn
        self.max_retries = max_retries
        self.speed = float(self.rng.uniform(0.8, 1.0))  # this demonstrator's pace
        self.est = {n: Estimate(n) for n in spec.EXTERO_POINTS}
        self.obs: Obs | None = None
        self.grip = OPEN
        self.done = False
        self.retries = 0
        self._plan = self._run()

    # ------------------------------------------------------------------------------------------ interface
    def act(self, obs: dict) -> np.ndarray:
        self.obs = Obs(obs)
        for e in self.est.values():
            e.update(self.obs)
        try:
            action = next(self._plan)
        except StopIteration:  # pragma: no cover - _run never returns
            action = self._hold()
        return action.astype(np.float32)

    # ------------------------------------------------------------------------------------------ primitives
    def _hold(self) -> np.ndarray:
        return np.array([0.0, 0.0, 0.0, self.grip])

    def _vel_to(self, target: np.ndarray, speed: float = 1.0) -> np.ndarray:
        err = np.asarray(target) - self.obs.tcp
        v = GAIN * err / MAX_SPEED
        vmax = speed * self.speed
        n = np.max(np.abs(v))
        if n > vmax:
            v = v * (vmax / n)
        v = v + self.rng.normal(0.0, 0.02, 3) * (n > 0.2)  # a hand is never perfectly steady
        return np.concatenate([np.clip(v, -1, 1), [self.grip]])

    def move(self, target: Callable[[], np.ndarray] | np.ndarray, tol: float = 0.004, speed: float = 1.0,
             max_steps: int = 150, settle: float = 0.02) -> Iterator[np.ndarray]:
        """Go straight to ``target`` (re-evaluated every decision) until within ``tol`` and nearly still."""
        tf = target if callable(target) else (lambda t=np.asarray(target): t)
        for _ in range(max_steps):
            t = tf()
            if np.linalg.norm(t - self.obs.tcp) < tol and np.linalg.norm(self.obs.vel) < settle:
                return
            yield self._vel_to(t, speed)

    def travel(self, target: Callable[[], np.ndarray] | np.ndarray, z_safe: float = SAFE_Z, **kw):
        """Rise to ``z_safe``, move above the target, then descend to it."""
        tf = target if callable(target) else (lambda t=np.asarray(target): t)
        if np.linalg.norm(tf()[:2] - self.obs.tcp[:2]) > 0.03:
            z = max(z_safe, self.obs.tcp[2])
            yield from self.move(lambda: np.array([*self.obs.tcp[:2], z]) if abs(self.obs.tcp[2] - z) > 0.01
                                 else np.array([*tf()[:2], z]), tol=0.012, settle=1.0)
            yield from self.move(lambda: np.array([*tf()[:2], z]), tol=0.006, settle=0.05)
        yield from self.move(tf, **kw)

    def set_grip(self, value: float, wait: tuple[int, int] = (4, 7)) -> Iterator[np.ndarray]:
        self.grip = value
        for _ in range(int(self.rng.integers(*wait))):
            yield self._hold()

    def go_home(self) -> Iterator[np.ndarray]:
        home = HOME + self.rng.uniform(-0.01, 0.01, 3)
        yield from self.travel(home, tol=0.01, z_safe=SAFE_Z, settle=0.05)

    def lift(self, z: float, speed: float = 1.0) -> Iterator[np.ndarray]:
        xy = self.obs.tcp[:2].copy()
        yield from self.move(np.array([*xy, z]), tol=0.008, speed=speed, settle=1.0)

    # ------------------------------------------------------------------------------------------ the plan
    def _run(self) -> Iterator[np.ndarray]:
        body = getattr(self, f"_{self.skill}")
        while True:
            yield from body()
            yield from self.go_home()
            if self.goal_fn is None or self.goal_fn() or self.retries >= self.max_retries:
                break
            self.retries += 1
            for e in self.est.values():
                e.reset()
        self.done = True
        while True:
            yield self._hold()

    def _grasp(self, target: Callable[[], np.ndarray], z_safe: float = SAFE_Z) -> Iterator[np.ndarray]:
        """Open, travel above, descend onto ``target``, close."""
        if self.grip != OPEN:
            yield from self.set_grip(OPEN, (3, 5))
        yield from self.travel(lambda: target() + np.array([0, 0, 0.05]), z_safe=z_safe, tol=0.006)
        yield from self.move(target, tol=0.003, speed=0.5, settle=0.01)
        yield from self.set_grip(CLOSE)

    def _pull_open(self):
        h = self.est["drawer_handle"]
        dz = self.rng.uniform(0.006, 0.012)  # fingertips stay >= 1 cm above the drawer unit's roof
        yield from self._grasp(lambda: h() + np.array([0, 0, dz]))
        grasp_z = self.obs.tcp[2]
        # pull towards the robot (-x) until the drawer reaches its stop (the hand stalls there)
        x_open = DRAWER_CLOSED_HANDLE_X - DRAWER_TRAVEL - 0.01
        y = self.obs.tcp[1]
        stall = 0
        for _ in range(120):
            if self.obs.tcp[0] < x_open + 0.013:
                break
            stall = stall + 1 if abs(self.obs.vel[0]) < 0.004 else 0
            if stall > 8:
                break
            yield self._vel_to(np.array([x_open, y, grasp_z]), speed=0.8)
        yield from self.set_grip(OPEN, (3, 6))
        yield from self.lift(SAFE_Z)

    def _pick_drop(self):
        lid, tgt = self.est["lid"], self.est["unbox_target"]
        yield from self._grasp(lambda: lid() + np.array([0, 0, 0.010 + self.rng.uniform(-0.002, 0.002)]))
        yield from self.lift(0.36)
        if self.obs.force < 0.05:  # lost it: open and let the retry logic start over
            yield from self.set_grip(OPEN, (2, 3))
            return
        drop = lambda: tgt() + np.array([0, 0, 0.0625])  # noqa: E731 - lid bottom 2 cm above the pad
        yield from self.travel(drop, z_safe=0.36, tol=0.008)
        yield from self.set_grip(OPEN, (5, 8))
        yield from self.lift(0.25)

    def _rotate_open(self):
        h = self.est["door_handle"]
        yield from self._grasp(lambda: h() + np.array([0, 0, self.rng.uniform(-0.002, 0.002)]), z_safe=0.25)
        # follow the door's arc (hinge along x) up and over to ~105 deg; past 90 deg gravity takes it to its stop
        rel = self.obs.tcp[1:] - DOOR_HINGE_YZ
        radius = float(np.linalg.norm(rel))
        psi0 = float(np.arctan2(rel[1], -rel[0]))
        x = self.obs.tcp[0]
        psi_goal = psi0 + np.deg2rad(106)
        stall = 0
        for _ in range(200):
            rel = self.obs.tcp[1:] - DOOR_HINGE_YZ
            psi = float(np.arctan2(rel[1], -rel[0]))
            if psi >= psi_goal:
                break
            stall = stall + 1 if np.linalg.norm(self.obs.vel) < 0.004 else 0
            if stall > 10:
                break
            nxt = min(psi + np.deg2rad(12), psi_goal + np.deg2rad(3))
            p = np.array([x, DOOR_HINGE_YZ[0] - radius * np.cos(nxt), DOOR_HINGE_YZ[1] + radius * np.sin(nxt)])
            yield self._vel_to(p, speed=0.7)
        yield from self.set_grip(OPEN, (3, 5))
        yield from self.lift(SAFE_Z)

    def _pick_place(self):
        rack, tgt = self.est["rack"], self.est["rack_target"]
        yield from self._grasp(lambda: rack() + np.array([0, 0, 0.015 + self.rng.uniform(-0.002, 0.002)]), z_safe=0.25)
        yield from self.lift(0.22)
        if self.obs.force < 0.05:
            yield from self.set_grip(OPEN, (2, 3))
            return
        place = lambda: tgt() + np.array([0, 0, 0.022 + 0.015 + 0.003])  # noqa: E731 - rack 3 mm above the top
        yield from self.travel(place, z_safe=0.22, tol=0.004, speed=0.6)
        yield from self.set_grip(OPEN, (5, 8))
        yield from self.lift(0.25)

    def _pick_insert(self):
        vial, rack = self.est["vial"], self.est["rack"]
        yield from self._grasp(lambda: vial() + np.array([0, 0, 0.024 + self.rng.uniform(-0.002, 0.002)]))
        yield from self.lift(0.36)
        if self.obs.force < 0.05:
            yield from self.set_grip(OPEN, (2, 3))
            return
        # above the centre hole, vial bottom 1.2 cm above the rack top; align; lower it in; let go just above the bottom
        above = lambda: rack() + np.array([0, 0, 0.0215 + 0.064 + 0.012])  # noqa: E731
        yield from self.travel(above, z_safe=0.36, tol=0.006)
        yield from self.move(above, tol=0.0015, speed=0.3, settle=0.005, max_steps=60)
        bottom = lambda: rack() + np.array([0, 0, -0.013 + 0.064 + 0.003])  # noqa: E731
        yield from self.move(lambda: np.array([*rack()[:2], bottom()[2]]), tol=0.003, speed=0.25, settle=0.01,
                             max_steps=60)
        yield from self.set_grip(OPEN, (5, 8))
        yield from self.lift(0.30)

    def _push(self):
        rack, end = self.est["rack"], self.est["conveyor_end"]
        yield from self.set_grip(CLOSE, (3, 5))
        z = lambda: rack()[2] + 0.020  # noqa: E731 - closed fingertips 8 mm above the rack's bottom (no tipping)
        start = lambda: np.array([rack()[0], rack()[1] + 0.065, z()])  # noqa: E731
        yield from self.travel(start, z_safe=0.25, tol=0.004)
        x0, z0 = rack()[0], z()
        goal_y = end()[1] + 0.0225 + 0.02
        yield from self.move(np.array([x0, goal_y, z0]), tol=0.003, speed=0.45, settle=0.01, max_steps=120)
        yield from self.move(np.array([x0, goal_y + 0.03, z0]), tol=0.006, speed=0.6, settle=1.0)
        yield from self.lift(0.25)

    def _push_button(self):
        b = self.est["button"]
        yield from self.set_grip(CLOSE, (3, 5))
        yield from self.travel(lambda: b() + np.array([0, 0, 0.06]), z_safe=0.25, tol=0.004)
        press = lambda: b() + np.array([0, 0, 0.034 - 0.02])  # noqa: E731 - fingertips 2 cm into the cap's travel
        for _ in range(40):
            if self.obs.button_pressed:
                break
            yield self._vel_to(press(), speed=0.5)
        for _ in range(int(self.rng.integers(1, 3))):
            yield self._hold()
        yield from self.lift(0.25)


class ScenarioSequencer:
    """Runs the chain's skills in order (the gating network's demonstrator) and reports its expert weights.

    ``stage_fn()`` returns the index of the first unfinished stage (the env's ``current_stage``); ``goal_fn(skill)``
    tells whether a skill's goal holds (used for retries).
    """

    def __init__(self, chain: tuple[str, ...], rng: np.random.Generator | None = None,
                 stage_fn: Callable[[], int] | None = None, goal_fn: Callable[[str], bool] | None = None):
        self.chain = tuple(chain)
        self.rng = rng if rng is not None else np.random.default_rng()
        self.stage_fn = stage_fn
        self.goal_fn = goal_fn
        self.stage = 0
        self.script = self._make(0)
        self.weights = self._one_hot(self.chain[0])

    def _make(self, i: int) -> SkillScript:
        skill = self.chain[i]
        goal = (lambda s=skill: self.goal_fn(s)) if self.goal_fn else None
        return SkillScript(skill, self.rng, goal_fn=goal)

    @staticmethod
    def _one_hot(skill: str) -> np.ndarray:
        w = np.zeros(spec.N_SKILLS, dtype=np.float32)
        w[spec.SKILLS.index(skill)] = 1.0
        return w

    @property
    def active_skill(self) -> str:
        return self.chain[self.stage]

    def act(self, obs: dict) -> tuple[np.ndarray, np.ndarray]:
        """Returns (action, expert weights)."""
        if self.script.done and self.stage + 1 < len(self.chain):
            nxt = self.stage_fn() if self.stage_fn else self.stage + 1
            self.stage = min(max(nxt, self.stage + 1), len(self.chain) - 1)
            self.script = self._make(self.stage)
            self.weights = self._one_hot(self.active_skill)
        return self.script.act(obs), self.weights.copy()


def make_demonstrator(env, rng: np.random.Generator | None = None):
    """A demonstrator for ``env`` (a RomanLabEnv, unwrapped or not): a SkillScript or a ScenarioSequencer."""
    lab = env.unwrapped
    rng = rng if rng is not None else np.random.default_rng()
    if len(lab.chain) == 1:
        return SkillScript(lab.chain[0], rng, goal_fn=lambda: lab.scene.goal(lab.chain[0]))
    return ScenarioSequencer(lab.chain, rng, stage_fn=lab.current_stage, goal_fn=lab.scene.goal)


def play_episode(env, seed: int, on_step: Callable | None = None, rng: np.random.Generator | None = None) -> dict:
    """Run the scripted demonstrator for one episode of ``env`` (a gym env with its TimeLimit).

    ``on_step(obs, action, weights, reward, terminated, truncated, info)`` is called after every step, with the
    observation the action was chosen from. Returns ``{"success", "steps", "return", "stages"}``.
    """
    obs, info = env.reset(seed=seed)
    demo = make_demonstrator(env, rng if rng is not None else np.random.default_rng(seed))
    total, steps = 0.0, 0
    while True:
        out = demo.act(obs)
        action, weights = out if isinstance(out, tuple) else (out, ScenarioSequencer._one_hot(env.unwrapped.chain[0]))
        next_obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        steps += 1
        if on_step is not None:
            on_step(obs, action, weights, reward, terminated, truncated, info)
        obs = next_obs
        if terminated or truncated:
            break
    return {"success": bool(info["is_success"]), "steps": steps, "return": total, "stages": info["stages"],
            "physics_unstable": bool(info["physics_unstable"])}
