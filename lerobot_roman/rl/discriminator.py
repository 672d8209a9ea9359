"""State-only GAIL discriminator, as in ML-Agents 0.15 (the version ROMAN trained with).

``D(s) = sigmoid(MLP(s))`` with two hidden layers of 128 SiLU units, on the *policy's normalised* observation (the
same slice and statistics the actor sees), no action. Loss::

    -mean(log D(s_E) + log(1 - D(s_pi))) + gp_weight * mean((||grad_x D(x)|| - 1)^2)

with ``x`` random per-sample interpolates of expert and policy states (WGAN-GP, weight 10 in ML-Agents). The reward
for a state is ``r_I = -log(1 - D(s) + 1e-7)``: large where the state looks like the demonstrations. Before the first
update :meth:`StateDiscriminator.reward` returns zeros (ML-Agents' reward is 0 until D has been trained once).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

EPS = 1e-7


class StateDiscriminator(nn.Module):
    """D(s) over normalised states of size ``n_in``; ``update`` takes one Adam step on a batch of each."""

    def __init__(self, n_in: int, hidden: tuple[int, ...] = (128, 128), lr: float = 3e-4, gp_weight: float = 10.0):
        super().__init__()
        dims = (n_in, *hidden)
        layers: list[nn.Module] = []
        for i, o in zip(dims[:-1], dims[1:], strict=True):
            layers += [nn.Linear(i, o), nn.SiLU()]
        layers.append(nn.Linear(dims[-1], 1))
        self.net = nn.Sequential(*layers)
        self.gp_weight = float(gp_weight)
        self.register_buffer("updates", torch.zeros((), dtype=torch.long))
        self.optimizer = torch.optim.Adam(self.parameters(), lr=lr)

    def logits(self, states: Tensor) -> Tensor:
        return self.net(states).squeeze(-1)

    def prob(self, states: Tensor) -> Tensor:
        """D(s) in (0, 1): the probability that ``states`` come from the demonstrations."""
        return torch.sigmoid(self.logits(states))

    @torch.no_grad()
    def reward(self, states: Tensor) -> Tensor:
        """``r_I = -log(1 - D(s) + 1e-7)`` per state; zeros until the first :meth:`update`."""
        if int(self.updates) == 0:
            return states.new_zeros(states.shape[:-1])
        return -torch.log1p(-self.prob(states) + EPS)

    def loss(self, expert: Tensor, policy: Tensor) -> tuple[Tensor, dict[str, float]]:
        d_e, d_p = self.prob(expert), self.prob(policy)
        bce = -(torch.log(d_e + EPS).mean() + torch.log(1.0 - d_p + EPS).mean())
        n = min(len(expert), len(policy))
        alpha = torch.rand(n, 1, dtype=expert.dtype, device=expert.device)
        mix = (alpha * expert[:n] + (1.0 - alpha) * policy[:n]).requires_grad_(True)
        (grad,) = torch.autograd.grad(self.prob(mix).sum(), mix, create_graph=True)
        gp = ((grad.norm(dim=-1) - 1.0) ** 2).mean()
        with torch.no_grad():
            acc = 0.5 * ((d_e > 0.5).float().mean() + (d_p < 0.5).float().mean())
            stats = {"d_loss": float(bce), "d_gp": float(gp), "d_expert": float(d_e.mean()),
                     "d_policy": float(d_p.mean()), "d_accuracy": float(acc)}  # fmt: skip
        return bce + self.gp_weight * gp, stats

    def update(self, expert: Tensor, policy: Tensor) -> dict[str, float]:
        """One Adam step on ``expert`` vs ``policy`` states (both normalised, (B, n_in)); returns the batch stats."""
        loss, stats = self.loss(expert, policy)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.updates += 1
        return stats
