"""TMP networks: discriminator and the auxiliary head that shares the student actor's first layer.

Imports torch, tensordict and rsl_rl only.
"""

from __future__ import annotations

import torch
import torch.nn as nn
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP, EmpiricalNormalization
from tensordict import TensorDict


class AuxHead(nn.Module):
    """Auxiliary network ``[1440*, 768] -> aux_dim`` (paper table: * = shared with the actor).

    ``hidden_dims`` are the head's own widths after the shared layer (``[768]`` for the paper).

    It runs the actor's own normaliser and first ``Linear + activation`` (``actor.mlp[0:2]``, the
    same parameters, not a copy) and adds its own layers, so ``L_aux`` shapes the actor's features.
    """

    def __init__(self, actor: MLPModel, aux_dim: int, hidden_dims: list[int], activation: str = "elu"):
        super().__init__()
        self._actor = [actor]  # not a submodule: its parameters belong to the actor
        first = actor.mlp[0]
        if not isinstance(first, nn.Linear):
            raise TypeError("AuxHead expects the actor MLP to start with nn.Linear")
        self.head = MLP(first.out_features, aux_dim, hidden_dims, activation)

    @property
    def actor(self) -> MLPModel:
        return self._actor[0]

    def shared_features(self, obs: TensorDict) -> torch.Tensor:
        latent = self.actor.get_latent(obs)
        return self.actor.mlp[1](self.actor.mlp[0](latent))

    def forward(self, obs: TensorDict) -> torch.Tensor:
        """Predicted auxiliary observation ``(B, aux_dim)``."""
        return self.head(self.shared_features(obs))


class Discriminator(nn.Module):
    """``D(s_{t-S+1:t}, a_t)`` -> logit ``(B,)``; ``sigmoid(logit)`` = P(action is the teacher's).

    The state history is normalised by a running mean/std (updated from rollouts only).
    """

    def __init__(self, state_dim: int, action_dim: int, hidden_dims: list[int], activation: str = "elu"):
        super().__init__()
        self.state_dim = state_dim
        self.action_dim = action_dim
        self.state_normalizer = EmpiricalNormalization(state_dim)
        self.mlp = MLP(state_dim + action_dim, 1, hidden_dims, activation)

    def forward(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        x = torch.cat([self.state_normalizer(state), action], dim=-1)
        return self.mlp(x).squeeze(-1)

    def logits_from_input(self, x: torch.Tensor) -> torch.Tensor:
        """Logit of an already normalised, concatenated input ``(B, state_dim + action_dim)``."""
        return self.mlp(x).squeeze(-1)

    def normalized_input(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.state_normalizer(state), action], dim=-1)

    def weight_sq_mean(self) -> torch.Tensor:
        """Sum over linear layers of the mean squared weight (the L2 term, see ``TMPStudent``)."""
        terms = [m.weight.square().mean() for m in self.mlp.modules() if isinstance(m, nn.Linear)]
        return torch.stack(terms).sum()
