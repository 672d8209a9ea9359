"""``roman_scripted``: the scripted demonstrator as a LeRobot teleoperator (``--teleop.type=roman_scripted``).

It drives a connected ``roman_lab`` robot of the same session (see :mod:`lerobot_roman.robot`) with the oracle
demonstrator of :mod:`lerobot_roman.env.oracle` (each action a function of the lab's current state), so
``lerobot-record`` records demonstrations unattended:

* skill task (``--robot.task=pick_place``): the skill's :class:`~lerobot_roman.env.oracle.SkillOracle`;
  ``get_action()`` returns the 4 action values keyed by :data:`~lerobot_roman.spec.ROBOT_ACTION_KEYS`;
* scenario or chain (``--robot.task=S4``): the paper's operator, a
  :class:`~lerobot_roman.env.oracle.ScenarioOracle` that activates the expert of the first stage whose goal does
  not hold; ``get_action()`` also returns the chosen one-hot expert weights keyed by
  :data:`~lerobot_roman.spec.EXPERT_WEIGHT_NAMES`, which the robot's gating-mode ``action_features`` record.

A fresh demonstrator style starts with every lab episode (the robot resets itself when an episode ends). Its random
variation (pace, grasp heights, home offset) comes from ``seed``.

This module also holds the experts hook of gating mode, :class:`Experts`, and its scripted implementation
:class:`ScriptedExperts`, used by ``roman_keyboard`` to run the expert a person selects.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from lerobot.teleoperators.config import TeleoperatorConfig
from lerobot.teleoperators.teleoperator import Teleoperator
from lerobot.utils.decorators import check_if_already_connected, check_if_not_connected

from lerobot_roman import spec
from lerobot_roman.robot import DEFAULT_SESSION, find_session, get_session

if TYPE_CHECKING:  # pragma: no cover
    from lerobot_roman.env.lab_env import RomanLabEnv


# ----------------------------------------------------------------------------------------------------------------
# The experts hook (gating mode)
# ----------------------------------------------------------------------------------------------------------------
class Experts(Protocol):
    """What executes the expert an operator selects in gating mode.

    ``reset(lab, rng)`` is called at the start of every lab episode with the live
    :class:`~lerobot_roman.env.lab_env.RomanLabEnv`; ``__call__(skill, obs)`` returns the 4-D action (float32 in
    [-1, 1], :data:`~lerobot_roman.spec.ACTION_NAMES`) of expert ``skill`` for the env observation ``obs``
    (``{"agent_pos": (9,), "environment_state": (29,)}``), once per decision. :class:`ScriptedExperts` is the
    scripted implementation; trained experts (e.g. the seven networks of a ``roman_moe`` checkpoint, each on its
    :data:`~lerobot_roman.spec.SKILL_OBS` slice) plug in by assigning an object with these two methods to a
    teleoperator's ``experts`` attribute.
    """

    def reset(self, lab: RomanLabEnv, rng: np.random.Generator) -> None: ...

    def __call__(self, skill: str, obs: dict) -> np.ndarray: ...


class ScriptedExperts:
    """The seven oracle skills as experts: one :class:`~lerobot_roman.env.oracle.SkillOracle` per skill.

    A skill's oracle (with a style drawn for this lab episode) is created the first time its expert runs; its
    action is a function of the lab's current state, so switching between experts needs no bookkeeping. An expert
    whose goal holds goes home and stays there until another expert is selected.
    """

    def __init__(self):
        self._lab = None
        self._rng = np.random.default_rng()
        self._scripts: dict[str, Any] = {}

    def reset(self, lab: RomanLabEnv, rng: np.random.Generator) -> None:
        self._lab, self._rng, self._scripts = lab, rng, {}

    def __call__(self, skill: str, obs: dict) -> np.ndarray:
        if self._lab is None:
            raise RuntimeError("ScriptedExperts: call reset(lab, rng) at the start of a lab episode before acting")
        if skill not in self._scripts:
            from lerobot_roman.env.oracle import SkillOracle, Style

            self._scripts[skill] = SkillOracle(skill, Style.draw(self._rng))
        return self._scripts[skill](self._lab)


def action_dict(action: np.ndarray, weights: np.ndarray | None = None) -> dict[str, float]:
    """A teleoperator action keyed as the robot's ``action_features``: the 4 action values
    (:data:`~lerobot_roman.spec.ROBOT_ACTION_KEYS`), plus the 7 expert weights in gating mode."""
    out = {name: float(v) for name, v in zip(spec.ROBOT_ACTION_KEYS, np.asarray(action).reshape(-1), strict=True)}
    if weights is not None:
        out.update({name: float(v) for name, v in zip(spec.EXPERT_WEIGHT_NAMES, weights, strict=True)})
    return out


def teleop_action_features() -> dict[str, type]:
    """Keys a ROMAN teleoperator may return: the 4 action values, and the 7 weights (only in gating mode)."""
    return {name: float for name in (*spec.ROBOT_ACTION_KEYS, *spec.EXPERT_WEIGHT_NAMES)}


# ----------------------------------------------------------------------------------------------------------------
# The teleoperator
# ----------------------------------------------------------------------------------------------------------------
@TeleoperatorConfig.register_subclass("roman_scripted")
@dataclass(kw_only=True)
class RomanScriptedTeleopConfig(TeleoperatorConfig):
    """The oracle demonstrator of the ROMAN lab (needs ``--robot.type=roman_lab`` in the same process).

    Args:
        session: The ``--robot.session`` of the ``roman_lab`` robot to drive (both default to ``"default"``).
        seed: Seed of the demonstrator's human-like variation; None: a fresh seed.
    """

    session: str = DEFAULT_SESSION
    seed: int | None = None

    def __post_init__(self):
        if not self.session:
            raise ValueError("--teleop.session must be a non-empty name (the default is 'default')")


class RomanScriptedTeleop(Teleoperator):
    """The oracle demonstrator behind LeRobot's teleoperator interface (see the module docstring).

    Attributes readable while recording: ``episode`` (the robot's lab episode the current demonstrator runs),
    ``last_expert_weights`` (gating mode, (7,)) and ``active_skill``.
    """

    config_class = RomanScriptedTeleopConfig
    name = "roman_scripted"

    def __init__(self, config: RomanScriptedTeleopConfig):
        super().__init__(config)
        self.config = config
        self._connected = False
        self._rng = np.random.default_rng(config.seed)
        self._demo = None
        self.episode: int | None = None
        self.last_expert_weights: np.ndarray | None = None
        self.active_skill: str | None = None

    @property
    def action_features(self) -> dict:
        robot = find_session(self.config.session)
        return dict(robot.action_features) if robot is not None else teleop_action_features()

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._connected

    @check_if_already_connected
    def connect(self, calibrate: bool = True) -> None:
        # lerobot-record connects the teleoperator before the robot: the robot is looked up at get_action().
        self._connected = True

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    @check_if_not_connected
    def get_action(self) -> dict[str, float]:
        robot = get_session(self.config.session, who="the roman_scripted teleoperator")
        if self._demo is None or self.episode != robot.episode:
            from lerobot_roman.env.oracle import make_oracle

            self._demo = make_oracle(robot.lab, self._rng)
            self.episode = robot.episode
        from lerobot_roman.env.oracle import oracle_action

        action, weights = oracle_action(self._demo, robot.lab)
        self.active_skill = spec.SKILLS[int(np.argmax(weights))]
        self.last_expert_weights = weights
        return action_dict(action, weights if robot.gating else None)

    def send_feedback(self, feedback: dict[str, Any]) -> None:
        pass

    @check_if_not_connected
    def disconnect(self) -> None:
        self._connected = False
        self._demo = None
