"""Configuration of the ``roman_lab`` robot (``--robot.type=roman_lab``).

LeRobot's device factory finds the robot class from this module's name: ``config_roman_lab`` -> ``roman_lab`` ->
:class:`lerobot_roman.robot.roman_lab.RomanLab`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lerobot.robots.config import RobotConfig

from lerobot_roman import spec
from lerobot_roman.robot import DEFAULT_SESSION


@RobotConfig.register_subclass("roman_lab")
@dataclass(kw_only=True)
class RomanLabConfig(RobotConfig):
    """The simulated ROMAN lab (MuJoCo Franka Panda) as a LeRobot robot.

    Fields most users change: ``task``, ``noise_cm``, ``dataset_root`` (to get a trainable ROMAN dataset out of
    lerobot-record) and ``use_cameras``.

    Args:
        task: What the lab runs: a skill (``pick_place``, ...: a skill dataset), a scenario ``S1`` .. ``S7`` or a
            contiguous chain such as ``pick_insert->push`` (gating mode: the action carries the 7 expert weights).
            See :data:`lerobot_roman.spec.SKILLS` and :data:`lerobot_roman.spec.SCENARIOS`.
        noise_cm: Standard deviation (cm) of the Gaussian noise on the observed object positions (the paper sweeps
            0 - 2.5 cm).
        seed: Seed of the first lab episode (start pose, fixture jitter, noise); later episodes continue the same
            random stream, so a seeded session is reproducible. None: a fresh seed.
        use_cameras: Also observe the ``top`` and ``side`` cameras (uint8 ``image_size`` RGB), recorded by
            lerobot-record as ``observation.images.top`` / ``observation.images.side``. Off by default: the policy
            is state-based and rendering costs time on every decision.
        image_size: (height, width) of the camera images.
        max_episode_steps: Time limit of a lab episode in decisions (10 per second); None: the task's own limit
            (400 for a skill, 300 per skill of a chain). The lab resets itself when it is reached.
        session: Name under which the connected robot registers itself for the ``roman_scripted`` and
            ``roman_keyboard`` teleoperators (their ``--teleop.session`` must match); only needs changing when one
            process runs several labs.
        dataset_root: The ``--dataset.root`` of this lerobot-record run. When set, the robot logs every step and,
            when lerobot-record disconnects it (after the dataset is finalised), rewrites the recording into the
            ROMAN dataset layout (``observation.state`` 9 + ``observation.environment_state`` 29, ``action`` 4,
            ``expert_weights`` 7 in gating mode, ``next.reward/done/success``, ``sim_state``, ``meta/roman.json``).
            None: the recording keeps lerobot-record's layout (observation.state = all 38 values, action = 4 or 11
            values). The whole dataset must be recorded in one run (not with ``--resume=true``).
        rerun_file: Where LeRobot's Rerun stream goes when ``--display_data=true`` runs without a display
            (no ``DISPLAY`` / ``WAYLAND_DISPLAY``): the viewer LeRobot tries to spawn cannot open a window, and
            without a working sink lerobot-record hangs at exit. ``connect()`` redirects the stream to this ``.rrd``
            file (open it later with ``rerun FILE``). Empty string: leave the stream alone (e.g. when streaming to a
            remote viewer with ``--display_ip`` / ``--display_port``).
        sim_state: Record ``sim_state`` (the full simulator state of each frame's observation, float32) in the
            converted dataset, which lets viewers replay the exact poses. Only used with ``dataset_root``.
    """

    task: str = "pick_place"
    noise_cm: float = 0.0
    seed: int | None = None
    use_cameras: bool = False
    image_size: tuple[int, int] = (128, 128)
    max_episode_steps: int | None = None
    session: str = DEFAULT_SESSION
    dataset_root: str | None = None
    rerun_file: str = "roman_record.rrd"
    sim_state: bool = True

    def __post_init__(self):
        super().__post_init__()
        spec.resolve_task(self.task)  # ValueError listing the valid tasks
        if isinstance(self.noise_cm, bool) or not isinstance(self.noise_cm, (int, float)) or not (
            math.isfinite(self.noise_cm) and self.noise_cm >= 0
        ):
            raise ValueError(
                f"--robot.noise_cm must be a finite number >= 0 (the paper uses 0 - 2.5), got {self.noise_cm!r}"
            )
        size = tuple(self.image_size)
        if len(size) != 2 or not all(isinstance(s, int) and s > 0 for s in size):
            raise ValueError(
                f"--robot.image_size must be two positive integers (height, width), got {self.image_size!r}"
            )
        self.image_size = size
        if self.max_episode_steps is not None and self.max_episode_steps <= 0:
            raise ValueError(
                f"--robot.max_episode_steps must be a positive number of decisions or None (the task's limit), "
                f"got {self.max_episode_steps!r}"
            )
        if not self.session:
            raise ValueError("--robot.session must be a non-empty name (the default is 'default')")
        if self.dataset_root == "":
            self.dataset_root = None

    @property
    def task_spec(self) -> spec.TaskSpec:
        """The resolved task (its name and chain of skills)."""
        return spec.resolve_task(self.task)

    @property
    def gating(self) -> bool:
        """True for scenarios and chains: the action carries the expert weights (MN demonstrations)."""
        return not self.task_spec.is_skill
