"""Does the demos' hindsight gripper ramp help behavioural cloning? In-memory BC of single experts, with and without.

    python benchmarks/bc_gripper_ramp.py [--skills pick_place pull_open] [--episodes 20] [--steps 800] [--eval 20]

For each skill: ``--episodes`` scripted demos at σ = 0.5 cm (seeds 1000, 1001, ..., the successful ones), recorded
once with the generator's gripper ramps (:data:`lerobot_roman.datasets.generate.GRIPPER_RAMP_FRAMES`) and once
with the raw step (``gripper_ramp_frames=0``); the same expert network (3 x 256, seeded) is trained on each with
the policy's own BC loss (AdamW 1e-3, batch 256, grad clip 10, like lerobot-train's defaults for roman_moe), then
runs ``--eval`` episodes alone (seeds 100000...) in the lab at σ = 0.5 cm. Prints one line per (skill, ramp).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

from lerobot_roman import spec
from lerobot_roman.datasets.generate import GRIPPER_RAMP_FRAMES, run_episode
from lerobot_roman.env import make_env
from lerobot_roman.policies.roman_moe import RomanMoeConfig, RomanMoePolicy


def _demos(skill: str, episodes: int, ramp: int) -> dict[str, torch.Tensor]:
    frames, seed = [], 1000
    while len(frames) < episodes:
        r = run_episode(skill, seed, noise_cm=0.5, gripper_ramp_frames=ramp)
        seed += 1
        if r["success"]:
            frames.append(r["frames"])
    cat = {k: torch.as_tensor(np.concatenate([f[k] for f in frames])) for k in (spec.OBS_STATE_KEY,
                                                                                 spec.OBS_ENV_STATE_KEY,
                                                                                 spec.ACTION_KEY)}  # fmt: skip
    return {OBS_STATE: cat[spec.OBS_STATE_KEY], OBS_ENV_STATE: cat[spec.OBS_ENV_STATE_KEY], ACTION: cat[spec.ACTION_KEY]}


def _train(skill: str, demos: dict[str, torch.Tensor], steps: int, seed: int) -> RomanMoePolicy:
    torch.manual_seed(seed)
    cfg = RomanMoeConfig(
        device="cpu", train_target=skill, mode=skill,
        input_features={OBS_STATE: PolicyFeature(FeatureType.STATE, (9,)),
                        OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (29,))},
        output_features={ACTION: PolicyFeature(FeatureType.ACTION, (4,))},
    )  # fmt: skip
    policy = RomanMoePolicy(cfg).train()
    net = policy.network(skill)
    x = torch.cat([demos[OBS_STATE], demos[OBS_ENV_STATE]], 1)[:, net.obs_idx]
    net.set_obs_stats(x.mean(0), x.std(0), cfg.obs_std_floor)
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-3, weight_decay=0.0)
    g = torch.Generator().manual_seed(seed)
    n = len(demos[ACTION])
    for _ in range(steps):
        i = torch.randint(0, n, (256,), generator=g)
        loss, _ = policy.forward({k: v[i] for k, v in demos.items()})
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.get_optim_params(), 10.0)
        opt.step()
    return policy.eval()


def _success(policy: RomanMoePolicy, skill: str, episodes: int) -> int:
    wins = 0
    env = make_env(skill, noise_cm=0.5, disable_env_checker=True)
    with torch.inference_mode():
        for k in range(episodes):
            obs, info = env.reset(seed=100_000 + k)
            while True:
                a = policy.select_action({OBS_STATE: torch.as_tensor(obs["agent_pos"][None]),
                                          OBS_ENV_STATE: torch.as_tensor(obs["environment_state"][None])})
                obs, _, term, trunc, info = env.step(a[0].numpy())
                if term or trunc:
                    break
            wins += bool(info["is_success"])
    env.close()
    return wins


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skills", nargs="+", default=["pick_place", "pull_open"], choices=spec.SKILLS)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--steps", type=int, default=800)
    parser.add_argument("--eval", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    for skill in args.skills:
        for ramp in (0, GRIPPER_RAMP_FRAMES):
            t = time.perf_counter()
            policy = _train(skill, _demos(skill, args.episodes, ramp), args.steps, args.seed)
            wins = _success(policy, skill, args.eval)
            print(json.dumps({"skill": skill, "gripper_ramp_frames": ramp, "bc_steps": args.steps, "batch": 256,
                              "demos": args.episodes, "success": f"{wins}/{args.eval}",
                              "wall_s": round(time.perf_counter() - t, 1)}), flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
