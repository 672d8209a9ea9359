"""Stage 2 of ROMAN: online fine-tuning by PPO (stable-baselines3) with a state-only GAIL reward.

The pieces, each small and tested on its own:

* :mod:`.discriminator`: the state-only GAIL discriminator D(s) (2 x 128 SiLU, BCE + gradient penalty) and its
  reward ``r_I = -log(1 - D(s))``.
* :mod:`.rewards`: the VecEnv wrapper that replaces the env reward by ``w_I * r_I(s_t) + w_E * r_E``.
* :mod:`.policy`: the SB3 actor-critic whose actor is the roman_moe network's own tensors.
* :mod:`.envs`: the lab with a flat observation, and the gating env with the frozen experts inside.
* :mod:`.hybrid`: ``lerobot-roman train-hybrid``'s trainer (PPO + GAIL + inline BC, ablations, checkpoints).
* :mod:`.resume`: the exact-resume state saved beside each checkpoint (SB3's, the envs', the RNGs').

Nothing here is imported by ``import lerobot_roman``; stable-baselines3 comes with the ``rl`` extra.
"""
