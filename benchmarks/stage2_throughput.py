"""Stage-2 throughput: env steps/s while ``train-hybrid`` learns, against the same envs stepped by the same policy
with no learning, and where the rest of the time goes.

    python benchmarks/stage2_throughput.py --policy.path BC_CKPT --demos DEMOS/push --target push \\
        --n-envs 2 --rollouts 3 [--out DIR]

Three figures, each over ``--rollouts`` x buffer env steps of the target's task, the network's mean actions:

* **the cores**: ``--env-workers`` independent processes, each stepping one env with its own copy of the network
  (what the cores can step with no learning and no synchronisation);
* **no learning**: the envs as ``train-hybrid`` builds them (:meth:`~lerobot_roman.rl.hybrid.HybridTrainer._venv`:
  ``--n-envs`` envs on ``--env-workers`` processes, the GAIL reward wrapper), stepped by the batch of actions;
* **learning**: ``model.learn`` on those envs (no periodic evaluations, no checkpoints), its parts timed: collecting
  the rollout (SB3's loop: the policy, the value head, the buffer; the envs), the discriminator's updates, PPO's
  update, the inline BC epochs.

Prints the three and the ratio of learning to the cores; ``--out`` also writes ``throughput.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def _timed(stats: dict, key: str, fn):
    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            stats[key] = stats.get(key, 0.0) + time.perf_counter() - t

    return wrapper


def _free_run(policy_path: str, target: str, task: str, steps: int, seed: int) -> float:
    """One process, one env, the network's mean actions: env steps/s."""
    import torch

    from lerobot_roman.rl.envs import make_env_fn
    from lerobot_roman.rl.hybrid import load_policy

    torch.set_num_threads(1)
    net = load_policy(policy_path, target).network(target)
    env = make_env_fn(task, 0.5, seed)()
    obs, _ = env.reset(seed=seed)
    t = time.perf_counter()
    with torch.no_grad():
        for _ in range(steps):
            obs, _, term, trunc, _ = env.step(net(torch.as_tensor(obs[None])).clamp(-1, 1).numpy()[0])
            if term or trunc:
                obs, _ = env.reset()
    return steps / (time.perf_counter() - t)


def main() -> None:
    import torch

    from lerobot_roman.rl.hybrid import HybridConfig, HybridTrainer, _rollout_callback

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy.path", dest="policy_path", required=True)
    p.add_argument("--demos", type=Path, required=True)
    p.add_argument("--target", default="push")
    p.add_argument("--n-envs", type=int, default=2)
    p.add_argument("--env-workers", type=int, default=2)
    p.add_argument("--buffer", type=int, default=10240)
    p.add_argument("--rollouts", type=int, default=3)
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args()
    torch.set_num_threads(1)
    import tempfile

    work = Path(tempfile.mkdtemp(prefix="stage2_throughput_"))
    cfg = HybridConfig(target=a.target, n_envs=a.n_envs, env_workers=a.env_workers, buffer=a.buffer,
                       steps=a.rollouts * a.buffer, eval_episodes=0)  # fmt: skip
    steps = a.rollouts * a.buffer

    # the cores: independent processes, no synchronisation
    import concurrent.futures as cf
    import multiprocessing as mp

    with cf.ProcessPoolExecutor(a.env_workers, mp_context=mp.get_context("forkserver")) as pool:
        cores = sum(pool.map(_free_run, *zip(*[(a.policy_path, a.target, cfg.task, steps // a.env_workers, i)
                                               for i in range(a.env_workers)])))

    # no learning: the same envs, the network's mean actions for the batch of observations
    trainer = HybridTrainer(cfg, a.policy_path, a.demos, work / "plain")
    venv = trainer._venv()
    obs = venv.reset()
    t = time.perf_counter()
    with torch.no_grad():
        for _ in range(steps // a.n_envs):
            act = trainer.network(torch.as_tensor(obs)).clamp(-1, 1).numpy()
            obs, _, _, _ = venv.step(act)
    plain_s = time.perf_counter() - t
    venv.close()
    plain = steps / plain_s

    # learning: model.learn over the same steps, its parts timed
    trainer = HybridTrainer(cfg, a.policy_path, a.demos, work / "learn")
    venv = trainer._venv()
    model = trainer._model(venv)
    parts: dict[str, float] = {}
    model.collect_rollouts = _timed(parts, "collect rollouts", model.collect_rollouts)
    bc_step = model.bc.step if model.bc is not None else None
    model.train = _timed(parts, "PPO update + inline BC", model.train)
    if bc_step is not None:
        model.bc.step = _timed(parts, "inline BC", bc_step)
    trainer.on_rollout_end = _timed(parts, "discriminator updates", trainer.on_rollout_end)
    t = time.perf_counter()
    model.learn(steps, callback=_rollout_callback(trainer), progress_bar=False)
    learn_s = time.perf_counter() - t
    venv.close()
    learn = steps / learn_s
    parts["PPO update"] = parts.pop("PPO update + inline BC") - parts.get("inline BC", 0.0)
    parts["collect rollouts"] -= parts.get("discriminator updates", 0.0)  # (on_rollout_end runs inside it)
    result = {"target": a.target, "n_envs": a.n_envs, "env_workers": a.env_workers, "buffer": a.buffer,
              "env_steps": steps, "cores_steps_per_s": round(cores, 1), "no_learning_steps_per_s": round(plain, 1),
              "learning_steps_per_s": round(learn, 1), "ratio_to_cores": round(learn / cores, 3),
              "ratio_to_no_learning": round(learn / plain, 3),
              "learning_seconds": {k: round(v, 2) for k, v in parts.items()},
              "learning_total_s": round(learn_s, 2), "no_learning_total_s": round(plain_s, 2)}  # fmt: skip
    print(f"the cores:   {cores:.0f} env steps/s ({a.env_workers} independent processes, {steps} steps)")
    print(f"no learning: {plain:.0f} env steps/s ({a.n_envs} envs on {a.env_workers} processes)")
    print(f"learning:    {learn:.0f} env steps/s: {learn / cores:.2f} of the cores, {learn / plain:.2f} of no learning")
    for k, v in sorted(parts.items(), key=lambda kv: -kv[1]):
        print(f"  {k:24s} {v:7.1f} s  ({100 * v / learn_s:.0f} %)")
    if a.out is not None:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "throughput.json").write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
