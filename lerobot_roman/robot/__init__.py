"""The ROMAN lab as a LeRobot ``Robot``, for ``lerobot-record``, ``lerobot-teleoperate`` and ``lerobot-rollout``.

``roman_lab`` (:class:`~lerobot_roman.robot.roman_lab.RomanLab`, configured by
:class:`~lerobot_roman.robot.config_roman_lab.RomanLabConfig`) wraps the same simulation as the gym env
(:func:`lerobot_roman.env.make_env`): one ``get_observation()`` / ``send_action()`` pair is one 10 Hz decision of the
lab. It pairs with two teleoperators: ``roman_scripted`` (the oracle demonstrator, unattended) and
``roman_keyboard`` (a person at an X11 screen).

Recording demonstrations
------------------------
A skill dataset, unattended::

    lerobot-record --robot.type=roman_lab --robot.task=pick_place --robot.dataset_root=DIR \\
      --teleop.type=roman_scripted \\
      --dataset.repo_id=local/pick_place --dataset.root=DIR --dataset.single_task="<any text>" \\
      --dataset.fps=10 --dataset.num_episodes=20 --dataset.episode_time_s=40 --dataset.reset_time_s=0 \\
      --dataset.video=false --dataset.push_to_hub=false --play_sounds=false

Gating (MN) demonstrations: the same with ``--robot.task=S1`` .. ``S7`` (or a chain such as ``pick_insert->push``).

Recommended flags and what happens at the boundaries
----------------------------------------------------
* ``--dataset.fps=10``: the lab decides at 10 Hz and simulates one decision per loop iteration whatever the fps, so
  another rate would make the dataset's timestamps disagree with simulated time.
* ``--dataset.episode_time_s``: lerobot-record's episodes are wall-clock windows (``fps * episode_time_s`` frames at
  most; fewer when the loop falls behind). The lab itself starts a new episode (an env reset) as soon as the
  current one succeeds, fails (the hand strays, physics diverges) or reaches its time limit: LeRobot gives robots
  no reset hook, so the robot cannot wait for lerobot-record's boundaries. The first window starts with a fresh
  lab episode; later ones start wherever the lab is, and a window can hold the end of one lab episode and the start
  of the next. Make the window the task's time limit (``max_episode_steps / 10`` s: 40 s for a skill, 30 s per
  skill of a chain) so that a demonstration fits in one. Every frame stays a valid (observation, action) pair; in
  the converted layout ``next.done`` / ``next.success`` mark where lab episodes end, and the robot counts them
  (``RomanLab.episode``, ``episodes_done``, ``last_success``). With a keyboard listener (a display or a TTY) the
  right arrow or ``n`` ends a window early, e.g. right after a demonstration. For datasets with exactly one
  demonstration per episode, generated at simulation speed, use ``lerobot-roman demos``.
* ``--dataset.reset_time_s=0``: lerobot-record's "reset" phase keeps stepping the robot without recording; the lab
  resets itself, so the phase only wastes demonstrations. ``0`` skips it.
* ``--dataset.video=false`` unless ``--robot.use_cameras=true`` (state-only recordings have nothing to encode).

The ROMAN layout and the expert weights
---------------------------------------
lerobot-record can only write ``observation.state`` (every float the robot observes, here
:data:`~lerobot_roman.spec.PROPRIO_NAMES` then :data:`~lerobot_roman.spec.EXTERO_NAMES`, 38 values, under the
robot's keys :data:`~lerobot_roman.spec.ROBOT_OBS_KEYS`), camera images
and ``action``. In gating mode the teleoperator chooses the seven expert weights and runs the chosen expert, so the
robot's ``action_features`` are the 4 executed action values followed by the 7 weights
(:data:`~lerobot_roman.spec.EXPERT_WEIGHT_NAMES`): lerobot-record records them frame-exactly with the action, and the
robot executes the 4 action values.

With ``--robot.dataset_root`` set to the ``--dataset.root`` of the run, the robot turns the finished recording into
the layout every ROMAN dataset has (and ``roman_moe`` trains on) when lerobot-record disconnects it, after LeRobot's
``finalize()``: ``observation.state`` (9) and ``observation.environment_state`` (29), ``action`` (4), in gating mode
``expert_weights`` (7), ``next.reward`` / ``next.done`` / ``next.success`` and ``sim_state`` from the robot's own log
of every step, the spec's task strings, ``robot_type="roman_panda"`` and the ``meta/roman.json`` sidecar. Without
it the recording keeps lerobot-record's layout (still a valid LeRobotDataset) and the robot says so. Record a
converted dataset in one run (``--resume=true`` cannot append to it; merge datasets with lerobot-edit-dataset
instead). ``--dataset.push_to_hub=true`` pushes the converted files (LeRobot pushes after it disconnects the
robot), but the card it writes still lists the recorded features; push from the converted folder with
``LeRobotDataset(repo_id, root=DIR).push_to_hub()`` for a matching card.

Deploying a policy: lerobot-rollout
-----------------------------------
LeRobot's deployment CLI drives the lab with a ``roman_moe`` checkpoint (its preprocessor splits the robot's 38
floats back into ``observation.state`` and ``observation.environment_state``)::

    lerobot-rollout --robot.type=roman_lab --robot.task=pick_place --policy.path=CKPT --policy.mode=pick_place \
      --strategy.type=base --duration=60 --fps=10 --return_to_initial_position=false

``--policy.mode=blend`` with a scenario task (``--robot.task=S7``) runs the whole hierarchy; a policy brings no
operator weights, so the robot records none (it needs them only with ``--robot.dataset_root``). The robot's keys
carry LeRobot's hardware suffixes (:func:`~lerobot_roman.spec.robot_key`: ``ee_pos.x.pos``, ``ee_vel_cmd.x.vel``,
``gripper_cmd.pos``) because lerobot-rollout keeps only floats named ``*.pos`` / ``*.vel``. Two flags matter for a
velocity-controlled lab: ``--return_to_initial_position=false`` (LeRobot would send the captured ``*.pos``
readings back as position targets, which the lab refuses with that advice) and, with the ``dagger`` strategy,
``--strategy.smooth_handover=false`` (its hand-over ramps between velocity commands). While paused, LeRobot
repeats the last command, so the hand keeps moving at that velocity until the correction starts.

Human corrections (``--strategy.type=dagger --teleop.type=roman_keyboard``; ``roman_scripted`` stands in for the
person in the tests) are episodes of ``intervention`` frames in a ``rollout_*`` dataset; ``lerobot-roman dagger
--corrections DIR`` appends them to an expert's dataset as the next DAgger round and refits it
(:mod:`lerobot_roman.training.dagger`).

Session registry
----------------
Teleoperators never see the robot's observation in lerobot-record, but the scripted demonstrator and the experts
of gating mode need it. A connected ``roman_lab`` therefore registers itself under its ``session`` name (default
``"default"``) in this module, and ``roman_scripted`` / ``roman_keyboard`` look the robot up by the same name
(``--teleop.session``) at every ``get_action()``. lerobot-record connects the teleoperator before the robot, so the
look-up happens lazily, never at ``connect()``. Robot and teleoperator must live in the same process (they do in
lerobot-record and lerobot-teleoperate).

This package ``__init__`` stays import-cheap (no lerobot, torch or mujoco); the robot classes load on first use.
"""

from __future__ import annotations

import importlib
import threading
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from lerobot_roman.robot.roman_lab import RomanLab

DEFAULT_SESSION = "default"

_sessions: dict[str, Any] = {}
_lock = threading.Lock()


def register_session(name: str, robot: RomanLab) -> None:
    """Make ``robot`` the connected ``roman_lab`` of session ``name`` (called by ``RomanLab.connect``)."""
    with _lock:
        other = _sessions.get(name)
        if other is not None and other is not robot:
            raise ValueError(
                f"session {name!r} already belongs to another connected roman_lab robot; disconnect it first or give "
                f"this one its own --robot.session (and the same --teleop.session to its teleoperator)"
            )
        _sessions[name] = robot


def unregister_session(name: str, robot: RomanLab) -> None:
    """Remove ``robot`` from session ``name`` if it is the one registered there (called by ``disconnect``)."""
    with _lock:
        if _sessions.get(name) is robot:
            del _sessions[name]


def find_session(name: str) -> RomanLab | None:
    """The connected ``roman_lab`` robot of session ``name``, or None."""
    with _lock:
        return _sessions.get(name)


def get_session(name: str, who: str = "this teleoperator") -> RomanLab:
    """The connected ``roman_lab`` robot of session ``name``; a ValueError that says how to fix it otherwise."""
    robot = find_session(name)
    if robot is None:
        known = ", ".join(repr(s) for s in sorted(_sessions)) or "none"
        raise ValueError(
            f"{who} drives a roman_lab robot of session {name!r} in the same process, and none is connected "
            f"(connected sessions: {known}). Use --robot.type=roman_lab with the same --robot.session / "
            f"--teleop.session (both default to {DEFAULT_SESSION!r}) and connect the robot before the first action."
        )
    return robot


_LAZY = {
    "RomanLab": "lerobot_roman.robot.roman_lab",
    "RomanLabConfig": "lerobot_roman.robot.config_roman_lab",
    "finalize_recording": "lerobot_roman.robot.roman_lab",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'lerobot_roman.robot' has no attribute {name!r}")
