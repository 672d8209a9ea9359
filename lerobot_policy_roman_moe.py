"""LeRobot plugin shim.

LeRobot (``lerobot.utils.import_utils.register_third_party_plugins``) imports every installed distribution whose
name starts with ``lerobot_policy_`` / ``lerobot_env_`` / ... by that exact name. This module is that name: importing
it registers all of lerobot-roman's types (policy ``roman_moe``, env ``roman_lab``, robot ``roman_lab``,
teleoperators ``roman_keyboard`` and ``roman_scripted``) with every lerobot CLI, with no extra flag.
"""

import lerobot_roman  # noqa: F401
from lerobot_roman import register_lerobot_types

register_lerobot_types()
