"""Headless render speed of the lab's cameras (MUJOCO_GL=egl), fast profile vs full quality.

The fast profile (the default) draws the Panda's collision meshes instead of its 100k-face visual meshes; shadows,
reflections and multi-sampling are off in the model for both. Prints frames/s per camera image and a JSON line.

    MUJOCO_GL=egl python benchmarks/render_speed.py [--size 128] [--frames 100]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> None:
    from lerobot_roman.env import make_env

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--frames", type=int, default=100)
    args = p.parse_args()
    out = {}
    for quality in ("fast", "full"):
        env = make_env("S7", render_mode="rgb_array", render_camera="top", image_size=(args.size, args.size),
                       render_quality=quality)
        env.reset(seed=0)
        env.render()  # GL context and scene upload
        t0 = time.perf_counter()
        for _ in range(args.frames):
            env.render()
        fps = args.frames / (time.perf_counter() - t0)
        env.close()
        out[f"{quality}_fps"] = fps
        print(f"{quality:4s} {args.size}x{args.size}: {fps:6.1f} frames/s")
    out["size"] = args.size
    out["loadavg_1min"] = os.getloadavg()[0]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
