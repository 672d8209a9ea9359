"""Simulation speed of the lab against gymnasium-robotics' FetchPickAndPlace-v4, in one run.

Measures, single process, one thread, no rendering, including resets and gymnasium's default wrappers:

* our lab, task S7 (all fixtures live), random actions and the scripted demonstrator;
* ``FetchPickAndPlace-v4`` with random actions (gymnasium-robotics 1.4.2 needs a runtime fix on mujoco 4: its
  ``mujoco_utils`` compares ``model.jnt_type[i]`` to mujoco enums without ``int()``; patched here, in memory only).

Prints env steps/s, simulated seconds per env step and simulated-seconds per wall-second for each, and as its
last line a JSON object whose ``ratio`` is lab_random / fetch (target >= 1.0).

    python benchmarks/env_speed.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def _patch_gymnasium_robotics_for_mujoco4() -> None:
    import mujoco
    from gymnasium_robotics.utils import mujoco_utils as mu

    sizes = {int(mujoco.mjtJoint.mjJNT_FREE): (7, 6), int(mujoco.mjtJoint.mjJNT_BALL): (4, 3),
             int(mujoco.mjtJoint.mjJNT_HINGE): (1, 1), int(mujoco.mjtJoint.mjJNT_SLIDE): (1, 1)}

    def _slice(model, name, vel):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert j != -1, f"Joint with name '{name}' is not part of the model!"
        n = sizes[int(model.jnt_type[j])][1 if vel else 0]
        a = int(model.jnt_dofadr[j] if vel else model.jnt_qposadr[j])
        return slice(a, a + n)

    mu.get_joint_qpos = lambda m, d, name: d.qpos[_slice(m, name, False)].copy()
    mu.get_joint_qvel = lambda m, d, name: d.qvel[_slice(m, name, True)].copy()

    def set_qpos(m, d, name, value):
        d.qpos[_slice(m, name, False)] = np.asarray(value)

    def set_qvel(m, d, name, value):
        d.qvel[_slice(m, name, True)] = np.asarray(value)

    mu.set_joint_qpos, mu.set_joint_qvel = set_qpos, set_qvel


def _bench(make, policy, seconds: float, warmup: float = 2.0) -> dict:
    env = make()
    dt = env.unwrapped.dt if hasattr(env.unwrapped, "dt") else env.unwrapped.control_dt
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    act = policy(env)
    steps, t_start, episodes = 0, None, 0
    t0 = time.perf_counter()
    seed = 0
    while True:
        now = time.perf_counter()
        if t_start is None and now - t0 >= warmup:
            t_start, steps = now, 0
        if t_start is not None and now - t_start >= seconds:
            break
        obs, _, term, trunc, _ = env.step(act(obs, rng))
        steps += 1
        if term or trunc:
            seed += 1
            episodes += 1
            obs, _ = env.reset(seed=seed)
            act = policy(env)
    wall = time.perf_counter() - t_start
    env.close()
    return {"steps_per_s": steps / wall, "dt": dt, "sim_s_per_wall_s": steps * dt / wall, "episodes_ended": episodes}


def _random(env):
    space = env.action_space
    return lambda obs, rng: rng.uniform(space.low, space.high).astype(space.dtype)


def _scripted(env):
    from lerobot_roman.env.oracle import make_oracle, oracle_action

    demo = make_oracle(env, np.random.default_rng(0))

    def act(obs, rng):
        return oracle_action(demo, env)[0]

    return act


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=10.0, help="measured seconds per configuration")
    args = p.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")

    import gymnasium as gym

    from lerobot_roman.env import make_env

    _patch_gymnasium_robotics_for_mujoco4()
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)

    res = {
        "lab_S7_random": _bench(lambda: make_env("S7"), _random, args.seconds),
        "lab_S7_scripted": _bench(lambda: make_env("S7"), _scripted, args.seconds),
        "fetch_pick_and_place_v4_random": _bench(lambda: gym.make("FetchPickAndPlace-v4"), _random, args.seconds),
    }
    for name, r in res.items():
        print(f"{name:34s} {r['steps_per_s']:8.1f} steps/s x {r['dt']:.3f} s = {r['sim_s_per_wall_s']:6.1f} "
              f"sim-s per wall-s")
    fetch = res["fetch_pick_and_place_v4_random"]["sim_s_per_wall_s"]
    out = {
        "lab_random_sim_s_per_wall_s": res["lab_S7_random"]["sim_s_per_wall_s"],
        "lab_scripted_sim_s_per_wall_s": res["lab_S7_scripted"]["sim_s_per_wall_s"],
        "fetch_sim_s_per_wall_s": fetch,
        "ratio": res["lab_S7_random"]["sim_s_per_wall_s"] / fetch,
        "ratio_scripted": res["lab_S7_scripted"]["sim_s_per_wall_s"] / fetch,
        "loadavg_1min": os.getloadavg()[0],
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
