"""The ``roman_moe`` LeRobot policy: ROMAN's seven skill experts + gating network (or the monolithic baseline).

``configuration_roman_moe`` registers ``--policy.type=roman_moe``; LeRobot finds ``RomanMoePolicy`` and
``make_roman_moe_pre_post_processors`` by naming convention in the sibling ``modeling_`` / ``processor_`` modules.
"""

from .configuration_roman_moe import RomanMoeConfig
from .modeling_roman_moe import RomanMoePolicy
from .processor_roman_moe import make_roman_moe_pre_post_processors

__all__ = ["RomanMoeConfig", "RomanMoePolicy", "make_roman_moe_pre_post_processors"]
