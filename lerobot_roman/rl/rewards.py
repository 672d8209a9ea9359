"""The hybrid reward ``r = w_I * r_I(s_t) + w_E * r_E`` as a stable-baselines3 VecEnv wrapper.

``r_E`` is the lab's own reward (dense shaping plus the sparse success reward, see :mod:`lerobot_roman.env`);
``r_I = -log(1 - D(s_t))`` is the GAIL reward of the state the action was taken in (not the state it led to:
SB3's auto-reset returns the next episode's first observation for a finished env, so the wrapper keeps the
observation each action was chosen from). The defaults are the original configs' strengths (GAIL 1.0,
extrinsic 0.1). Each env's ``info`` gets ``r_ext`` and ``r_gail`` so that callbacks can log both.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from .discriminator import StateDiscriminator


class HybridRewardVecEnv(VecEnvWrapper):
    """Replace each step's reward by ``w_intrinsic * r_I + w_extrinsic * r_E``.

    ``featurize`` maps a batch of raw observations (n_envs, obs_dim) to the discriminator's input (the actor's
    normalised slice). With ``discriminator=None`` (or ``w_intrinsic=0``) there is no GAIL term.
    """

    def __init__(self, venv: VecEnv, discriminator: StateDiscriminator | None,
                 featurize: Callable[[torch.Tensor], torch.Tensor], w_intrinsic: float = 1.0,
                 w_extrinsic: float = 0.1):
        super().__init__(venv)
        if w_intrinsic < 0 or w_extrinsic < 0 or (w_intrinsic == 0 and w_extrinsic == 0):
            raise ValueError(f"reward weights must be >= 0 and not both 0, got w_I={w_intrinsic}, w_E={w_extrinsic}")
        if w_intrinsic > 0 and discriminator is None:
            raise ValueError("w_intrinsic > 0 needs a discriminator (or set w_intrinsic=0 for extrinsic reward only)")
        self.discriminator = discriminator
        self.featurize = featurize
        self.w_intrinsic = float(w_intrinsic)
        self.w_extrinsic = float(w_extrinsic)
        self._obs: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        self._obs = self.venv.reset()
        return self._obs

    def intrinsic(self, obs: np.ndarray) -> np.ndarray:
        """r_I for a batch of raw observations (zeros before the discriminator's first update)."""
        if self.discriminator is None or self.w_intrinsic == 0:
            return np.zeros(len(obs), dtype=np.float32)
        with torch.no_grad():
            feats = self.featurize(torch.as_tensor(obs, dtype=torch.float32))
            return self.discriminator.reward(feats).numpy().astype(np.float32)

    def step_wait(self):
        obs, r_ext, dones, infos = self.venv.step_wait()
        if self._obs is None:
            raise RuntimeError("HybridRewardVecEnv.step_wait before reset()")
        r_int = self.intrinsic(self._obs)
        reward = self.w_intrinsic * r_int + self.w_extrinsic * np.asarray(r_ext, dtype=np.float32)
        for info, e, i in zip(infos, r_ext, r_int, strict=True):
            info["r_ext"], info["r_gail"] = float(e), float(i)
        self._obs = obs
        return obs, reward.astype(np.float32), dones, infos
