"""A stable-baselines3 actor-critic whose actor **is** one roman_moe network (no copy, no conversion).

SB3's :class:`~stable_baselines3.common.policies.ActorCriticPolicy` computes ``mean = action_net(latent_pi)`` and a
diagonal Gaussian with the state-independent ``log_std``. Here the features are the full 38-d observation, the
actor's latent is that observation unchanged, ``action_net`` is the :class:`RomanMLP` (it selects and normalises
its own slice, exactly as in ``select_action``) and ``log_std`` is that network's ``log_std`` parameter. A PPO
update therefore changes the roman_moe policy's own tensors, and ``save_pretrained`` on it writes the fine-tuned
network. The critic is a separate :class:`RomanMLP` on the same slice with the same normalisation statistics
(ML-Agents' critic is also its own 3 x 256 network), with one output.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

from lerobot_roman.policies.roman_moe.modeling_roman_moe import RomanMLP


class _Extractor(nn.Module):
    """SB3's ``mlp_extractor``: the actor's latent is the observation itself, the critic's is its value."""

    def __init__(self, n_obs: int, critic: RomanMLP):
        super().__init__()
        self.critic = critic
        self.latent_dim_pi = n_obs
        self.latent_dim_vf = 1

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return features, self.critic(features)

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        return features

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        return self.critic(features)


def make_critic(actor: RomanMLP, hidden_dims: tuple[int, ...]) -> RomanMLP:
    """A value network on the actor's slice, with the actor's normalisation statistics."""
    critic = RomanMLP(actor.obs_names, 1, hidden_dims, activation=actor.activation, obs_clip=actor.obs_clip)
    critic.set_obs_stats(actor.obs_mean, actor.obs_std, 1e-12)
    return critic.to(actor.obs_mean.device)


class SharedActorPolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` with ``actor`` (a :class:`RomanMLP`) as its mean network and log-std.

    Extra keyword arguments: ``actor`` (the network to fine-tune, shared, not copied) and ``critic_hidden_dims``.
    """

    def __init__(self, observation_space, action_space, lr_schedule, *args, actor: RomanMLP,
                 critic_hidden_dims: tuple[int, ...] = (256, 256, 256), **kwargs):
        if action_space.shape != (actor.out_dim,):
            raise ValueError(f"the action space {action_space.shape} does not match the network's output "
                             f"({actor.out_dim},)")
        # (plain attributes until nn.Module.__init__ has run; _build registers the actor as ``action_net``)
        object.__setattr__(self, "_actor", actor)
        object.__setattr__(self, "_critic_hidden_dims", tuple(critic_hidden_dims))
        kwargs.setdefault("ortho_init", False)
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = _Extractor(self.features_dim, make_critic(self._actor, self._critic_hidden_dims))

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)  # builds the extractor, a throw-away Linear action_net / log_std, value_net
        self.action_net = self._actor
        self.log_std = self._actor.log_std
        self.value_net = nn.Identity()
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)
