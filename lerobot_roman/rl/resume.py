"""Exact resume of a ``train-hybrid`` run: the state beyond the weights, saved beside each checkpoint.

The weights travel as a roman_moe ``pretrained_model``; everything else a run needs to continue bit for bit lives
in ``checkpoints/<step>/hybrid_state.pt`` (:data:`STATE_FILE`, one ``torch.save`` dict), and most of it is
private state of stable-baselines3, gymnasium or the random generators, reached here and nowhere else:

* the PPO model's step and update counters, its critic and Adam state, SB3's last observations, episode-start
  flags and episode buffers (``model._last_obs``, ``model.ep_info_buffer`` ...);
* the inline BC term's Adam state and generator, the discriminator and its Adam state;
* every env's running episode through all its wrapper layers (:class:`~lerobot_roman.rl.envs.Resumable`, over
  ``VecEnv.env_method``) and the reward wrapper's pending observations;
* torch's, numpy's and Python's global RNG states (numpy's shuffles PPO's minibatches);
* the trainer's rollout count (the envs' seeds depend on it), its last logged stats and its wall-clock.

:func:`save_state` writes the file, :func:`read_state` reads it back (before the envs are built) and
:func:`load_state` puts it into a freshly built model and discriminator.
"""

from __future__ import annotations

from pathlib import Path

STATE_FILE = "hybrid_state.pt"


def _set_env_states(venv, states: list) -> None:
    """Each env's :meth:`~lerobot_roman.rl.envs.Resumable.set_run_state` with its own saved state."""
    for i, env_state in enumerate(states):
        venv.env_method("set_run_state", env_state, indices=[i])


def _run_state(model) -> dict:
    """What an exact resume needs beyond the weights and optimisers: the running episodes (every env's layers,
    see :class:`~lerobot_roman.rl.envs.Resumable`), SB3's last observations and episode buffers, and the random
    generators (numpy's shuffles PPO's minibatches, the BC term's own generator)."""
    import random

    import numpy as np

    envs = model.env.env_method("get_run_state")
    _set_env_states(model.env, envs)  # (restore them here too: a resumed run then matches bit for bit)
    return {"envs": envs, "reward_obs": model.env._obs,
            "last_obs": model._last_obs, "last_episode_starts": model._last_episode_starts,
            "ep_info_buffer": list(model.ep_info_buffer or []),
            "ep_success_buffer": list(model.ep_success_buffer or []),
            "numpy_rng": np.random.get_state(), "python_rng": random.getstate(),
            "bc_rng": model.bc.gen.get_state() if model.bc is not None else None}  # fmt: skip


def save_state(folder: Path, model, discriminator, *, rollouts: int, stats: dict, wall_s: float) -> None:
    """Write :data:`STATE_FILE` into the checkpoint ``folder``: the state of ``model`` (the PPO model, with its
    ``bc`` term and its envs) and ``discriminator`` (or None), the trainer's ``rollouts`` and ``stats``, and the
    run's wall-clock seconds so far, ``wall_s``."""
    import torch

    d = discriminator
    state = {"num_timesteps": model.num_timesteps, "n_updates": model._n_updates, "rollouts": rollouts,
             "critic": model.policy.mlp_extractor.critic.state_dict(),
             "ppo_optimizer": model.policy.optimizer.state_dict(),
             "bc_optimizer": model.bc.opt.state_dict() if model.bc is not None else None,
             "discriminator": d.state_dict() if d is not None else None,
             "d_optimizer": d.optimizer.state_dict() if d is not None else None,
             "torch_rng": torch.get_rng_state(), "stats": stats, **_run_state(model),
             "wall_s": wall_s}  # fmt: skip
    torch.save(state, Path(folder) / STATE_FILE)


def read_state(folder: Path) -> dict:
    """The dict :func:`save_state` wrote into the checkpoint ``folder``."""
    import torch

    return torch.load(Path(folder) / STATE_FILE, weights_only=False)


def load_state(model, discriminator, state: dict) -> None:
    """Restore ``state`` (from :func:`read_state`) into a freshly built PPO ``model`` (its envs and ``bc`` term)
    and ``discriminator`` (or None). The trainer's own ``rollouts`` and ``stats`` are its to take from ``state``.
    States of checkpoints written before exact resume lack the envs: those envs start new episodes."""
    import torch

    model.num_timesteps, model._n_updates = state["num_timesteps"], state["n_updates"]
    model.policy.mlp_extractor.critic.load_state_dict(state["critic"])
    model.policy.optimizer.load_state_dict(state["ppo_optimizer"])
    if model.bc is not None and state["bc_optimizer"] is not None:
        model.bc.opt.load_state_dict(state["bc_optimizer"])
    if discriminator is not None:
        discriminator.load_state_dict(state["discriminator"])
        discriminator.optimizer.load_state_dict(state["d_optimizer"])
    torch.set_rng_state(state["torch_rng"])
    if "envs" in state:
        import random
        from collections import deque

        import numpy as np

        _set_env_states(model.env, state["envs"])
        model.env._obs = state["reward_obs"]
        model._last_obs, model._last_episode_starts = state["last_obs"], state["last_episode_starts"]
        model.ep_info_buffer = deque(state["ep_info_buffer"], maxlen=model._stats_window_size)
        model.ep_success_buffer = deque(state["ep_success_buffer"], maxlen=model._stats_window_size)
        np.random.set_state(state["numpy_rng"])
        random.setstate(state["python_rng"])
        if model.bc is not None:
            model.bc.gen.set_state(state["bc_rng"])
