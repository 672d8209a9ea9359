"""Render docs/lab_cameras.png: the top and side cameras during an oracle S7 episode (full render quality).

    MUJOCO_GL=egl python docs/make_lab_image.py
"""

from pathlib import Path

import numpy as np
from PIL import Image

from lerobot_roman.env import make_env
from lerobot_roman.env.oracle import make_oracle, oracle_action


def main(step: int = 430, size: int = 360) -> None:
    env = make_env("S7", render_mode="rgb_array", render_camera="both", image_size=(size, size), render_quality="full")
    obs, _ = env.reset(seed=3)
    demo = make_oracle(env, np.random.default_rng(3))
    for _ in range(step):
        obs, *_ = env.step(oracle_action(demo, env)[0])
    out = Path(__file__).with_name("lab_cameras.png")
    Image.fromarray(env.render()).save(out)
    print(out, "stage", env.unwrapped.current_stage(), env.unwrapped.chain[env.unwrapped.current_stage()])


if __name__ == "__main__":
    main()
