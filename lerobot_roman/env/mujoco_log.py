"""MuJoCo's warnings as Python log lines instead of a ``MUJOCO_LOG.TXT`` in the working folder.

MuJoCo's default warning handler prints a warning and appends it to ``MUJOCO_LOG.TXT`` in the current folder.
:func:`route_mujoco_warnings` (called by the lab when it creates its simulation) installs a handler through
``mujoco.set_mju_user_warning`` (mujoco 3.x and 4.x) that sends them to the ``lerobot_roman.env.mujoco`` logger
instead, so they show up with the rest of the run's logging and no file appears. A handler installed by someone
else is left alone.
"""

from __future__ import annotations

import logging

logger = logging.getLogger("lerobot_roman.env.mujoco")


def _log_warning(msg: str) -> None:
    logger.warning("MuJoCo: %s", msg.strip())


def route_mujoco_warnings() -> bool:
    """Send MuJoCo's warnings to :data:`logger` unless a warning handler is installed already (idempotent).
    Returns whether :data:`logger` receives them."""
    import mujoco

    current = mujoco.get_mju_user_warning()
    if current is None:
        mujoco.set_mju_user_warning(_log_warning)
        return True
    return current is _log_warning
