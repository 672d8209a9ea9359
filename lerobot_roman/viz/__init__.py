"""Rerun views of the ROMAN lab: dataset replays (``lerobot-roman viz``) and live rollouts (``lerobot-roman rollout``).

The paper's key figure is the gating network's expert activations over time; every recording made here has the
seven expert weights as named, colour-stable series ``/weights/<skill>`` (colours from
:data:`lerobot_roman.spec.SKILL_COLORS`) next to the lab in 3D.

Modules (imported lazily; importing this package loads neither rerun, mujoco nor lerobot):

* :mod:`.scene3d`: MuJoCo model -> Rerun geometry, per-frame body poses, and :func:`log_lab_frame` for live
  logging from any loop (e.g. a LeRobot robot under ``lerobot-record --display_data=true``);
* :mod:`.blueprint`: entity paths, series styles and the default layout;
* :mod:`.replay`: ``lerobot-roman viz`` (a dataset episode, whole-episode ``send_columns``);
* :mod:`.rollout`: ``lerobot-roman rollout`` (a ``roman_moe`` policy or the scripted demonstrator, logged live);
* :mod:`.output`: .rrd file, ``--spawn``, ``--serve-web`` and headless ``--screenshot``.
"""

from __future__ import annotations


def log_lab_frame(env, weights=None, recording=None, send_blueprint: bool = True):
    """Log the lab's current state to Rerun (see :func:`lerobot_roman.viz.scene3d.log_lab_frame`)."""
    from lerobot_roman.viz.scene3d import log_lab_frame as _log

    return _log(env, weights, recording, send_blueprint)


__all__ = ["log_lab_frame"]
