"""The lab's skills, one table entry each: what the hand reaches for, when the goal holds, how progress is measured.

:data:`SKILL_DEFS` maps every name of :data:`lerobot_roman.spec.SKILLS` (in chain order) to a :class:`SkillDef`;
the scene's ``goal`` / ``progress`` and the env's reward, progress references and chain success read it instead of
branching on skill names. Adding a skill means: its entry in ``spec``, its fixture (``assets/lab.xml`` and the
stage layout in :meth:`~lerobot_roman.env.scene.LabScene.layout`) and one entry here.

Each entry's callables take the live :class:`~lerobot_roman.env.scene.LabScene`. Progress comes in two kinds:

* ``travel``: a joint's opening towards ``travel_goal`` (the drawer, the door, the button's travel);
* ``carry``: an object point towards a goal point (both :data:`~lerobot_roman.spec.EXTERO_POINTS`), as
  ``1 - |object - goal| / (that distance at reset)``.

Pure numpy (no mujoco): the scene imports it, it does not import the scene.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lerobot_roman.env.geometry import BUTTON_LATCH_FRACTION
from lerobot_roman.spec import EXTERO_POINTS, SKILLS

if TYPE_CHECKING:  # pragma: no cover
    from lerobot_roman.env.scene import LabScene

DRAWER_OPEN_FRACTION = 0.95  # paper: drawer >= 95 % open
DOOR_OPEN_FRACTION = 0.85  # paper: door >= 85 % of 120 deg


@dataclass(frozen=True)
class SkillDef:
    """One skill of the lab.

    Attributes:
        name: The skill's name in :data:`lerobot_roman.spec.SKILLS`.
        approach: The point (of ``spec.EXTERO_POINTS``) the single-skill reward draws the hand to.
        goal: ``goal(scene) -> bool``: whether the skill's goal holds (a geometric test on the simulated state).
        travel: Travel skills: ``travel(scene) -> float``, the fixture's opening; progress is
            ``clip(travel / travel_goal, 0, 1)``. None for carry skills.
        travel_goal: The opening at which a travel skill's progress reaches 1.
        carry: Carry skills: ``(object point, goal point)``; progress is ``clip(1 - |object - goal| / d0, 0, 1)``
            with ``d0`` that distance at reset (the env's progress reference). None for travel skills.
        kept: What this stage leaves that must still hold when a chain that runs later stages ends,
            ``kept(scene) -> bool`` (a later stage may move it within that: the pushed rack rides the running belt
            past the conveyor end). None: not checked again once the stage is completed.
    """

    name: str
    approach: str
    goal: Callable[[LabScene], bool]
    travel: Callable[[LabScene], float] | None = None
    travel_goal: float = 1.0
    carry: tuple[str, str] | None = None
    kept: Callable[[LabScene], bool] | None = None

    def __post_init__(self):
        if (self.travel is None) == (self.carry is None):
            raise ValueError(f"skill {self.name!r}: give exactly one of travel (an opening) or carry (two points)")
        for point in (self.approach, *(self.carry or ())):
            if point not in EXTERO_POINTS:
                raise ValueError(f"skill {self.name!r}: {point!r} is not one of spec.EXTERO_POINTS")

    def carry_points(self, scene: LabScene) -> tuple[np.ndarray, np.ndarray]:
        """World positions of a carry skill's object and goal points."""
        if self.carry is None:
            raise ValueError(self.name)
        obj, goal = self.carry
        return scene.point(obj), scene.point(goal)

    def progress(self, scene: LabScene, ref: dict[str, float]) -> float:
        """Shaping progress in [0, 1] towards the goal (``ref``: the carry distances at reset, by skill name)."""
        if self.goal(scene):
            return 1.0
        if self.travel is not None:
            return float(np.clip(self.travel(scene) / self.travel_goal, 0, 1))
        obj, goal = self.carry_points(scene)
        d0 = max(ref.get(self.name, 1.0), 1e-3)
        return float(np.clip(1.0 - np.linalg.norm(obj - goal) / d0, 0, 1))


SKILL_DEFS: dict[str, SkillDef] = {
    d.name: d
    for d in (
        SkillDef("pull_open", approach="drawer_handle",
                 goal=lambda sc: sc.drawer_opening() >= DRAWER_OPEN_FRACTION,
                 travel=lambda sc: sc.drawer_opening(), travel_goal=DRAWER_OPEN_FRACTION),
        SkillDef("pick_drop", approach="lid", goal=lambda sc: sc.lid_on_target(), carry=("lid", "unbox_target")),
        SkillDef("rotate_open", approach="door_handle",
                 goal=lambda sc: sc.door_opening() >= DOOR_OPEN_FRACTION,
                 travel=lambda sc: sc.door_opening(), travel_goal=DOOR_OPEN_FRACTION),
        SkillDef("pick_place", approach="rack", goal=lambda sc: sc.rack_on_target(), carry=("rack", "rack_target")),
        SkillDef("pick_insert", approach="vial", goal=lambda sc: sc.vial_in_rack(), carry=("vial", "rack"),
                 kept=lambda sc: sc.vial_in_rack()),  # the vial stays in its hole while the rack is pushed on
        SkillDef("push", approach="rack", goal=lambda sc: sc.rack_at_conveyor_end(), carry=("rack", "conveyor_end"),
                 kept=lambda sc: sc.rack_on_belt()),  # the running belt carries the rack past the conveyor end
        SkillDef("push_button", approach="button", goal=lambda sc: sc.button_latched,
                 travel=lambda sc: sc.button_travel(), travel_goal=BUTTON_LATCH_FRACTION),
    )
}
if tuple(SKILL_DEFS) != SKILLS:  # pragma: no cover - a skill added to spec without its entry here
    raise RuntimeError(f"lerobot_roman.env.skills defines {tuple(SKILL_DEFS)}, spec.SKILLS is {SKILLS}: "
                       f"every skill needs one SkillDef, in chain order")

OBJECT_GOAL_SKILLS: tuple[str, ...] = tuple(n for n, d in SKILL_DEFS.items() if d.carry is not None)


def skill_def(skill: str) -> SkillDef:
    """The table entry of ``skill``; a ValueError listing the valid skills otherwise."""
    try:
        return SKILL_DEFS[skill]
    except (KeyError, TypeError):
        raise ValueError(f"unknown skill {skill!r}; valid: {', '.join(SKILLS)}") from None
