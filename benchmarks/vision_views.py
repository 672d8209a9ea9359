"""What each of the lab's cameras sees along oracle episodes: per point, the share of decisions in which a view
sees it (MuJoCo's segmentation, as ``vision-data`` labels it), and per world coordinate the share in which at least
one view that measures that coordinate sees the point (the rest is held at its last known position at run time).

    python benchmarks/vision_views.py --tasks push S2 pick_insert --episodes 4 --cameras top side front

Prints one table per task (Markdown). Seeds 300000.. (never a training, held-out or evaluation seed of the vision
datasets or the tables).
"""

import argparse

import numpy as np

from lerobot_roman import spec


def _recorder(lab, seg, cams, bodies, opt, seen: list):
    """The ``on_step`` callback: each view's visibility of the nine points in the current state, appended to
    ``seen``."""
    from lerobot_roman.vision import cameras as C

    def on_step(*_):
        pts = lab.scene.points().reshape(-1, 3)
        row = []
        for name, cam in cams.items():
            seg.update_scene(lab.data, camera=name, scene_option=opt)
            row.append(C.visibility(seg.render(), cam.project(pts), bodies, lab.model))
        seen.append(row)

    return on_step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", nargs="+", default=["push", "S2", "pick_insert"])
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--cameras", nargs="+", default=["top", "side", "front"])
    ap.add_argument("--image-size", type=int, nargs=2, default=[128, 128])
    ap.add_argument("--seed", type=int, default=300_000)
    args = ap.parse_args()
    import mujoco

    from lerobot_roman.env import make_env, oracle
    from lerobot_roman.vision import cameras as C

    size = tuple(args.image_size)
    axes = "xyz"
    print(f"`python benchmarks/vision_views.py --tasks {' '.join(args.tasks)} --episodes {args.episodes} --cameras "
          f"{' '.join(args.cameras)}` (oracle episodes with the vision data's DART noise 0.3, seeds {args.seed}..)\n")
    for t, task in enumerate(args.tasks):
        env = make_env(task, disable_env_checker=True)
        lab = env.unwrapped
        seg = mujoco.Renderer(lab.model, height=size[0], width=size[1])
        seg.enable_segmentation_rendering()
        mujoco.mj_forward(lab.model, lab.data)
        cams = C.cameras(lab.model, lab.data, size, tuple(args.cameras))
        bodies = C.point_bodies(lab.model, lab.scene.ids.sites)
        _, opt = lab._renderer(size)
        seen = []  # per decision: (cameras, P) bool
        on_step = _recorder(lab, seg, cams, bodies, opt, seen)
        for e in range(args.episodes):
            oracle.play_episode(env, args.seed + 1000 * t + e, on_step=on_step, dart_sigma=0.3)
        seg.close()
        env.close()
        s = np.asarray(seen, bool)  # (T, cameras, P)
        names = list(cams)
        print(f"### {task} ({args.episodes} episodes, {len(s)} decisions)\n")
        print("| point | " + " | ".join(f"{c} sees" for c in names) + " | " +
              " | ".join(f"{a} measured" for a in axes) + " |")
        print("|---|" + "---:|" * (len(names) + 3))
        for k, p in enumerate(spec.EXTERO_POINTS):
            per_cam = [s[:, i, k].mean() for i in range(len(names))]
            cover = []
            for ax in range(3):
                by = [i for i, c in enumerate(names) if ax in C.MEASURES[c]]
                cover.append(s[:, by, k].any(axis=1).mean() if by else 0.0)
            print(f"| {p} | " + " | ".join(f"{v:.2f}" for v in per_cam) + " | " +
                  " | ".join(f"{v:.2f}" for v in cover) + " |")
        print()


if __name__ == "__main__":
    main()
