"""TMP networks: discriminator and the auxiliary head that shares the student actor's first layer.

Imports torch, tensordict and rsl_rl only.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F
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
        return self.first_layer(self.actor.get_latent(obs))

    def first_layer(self, latent: torch.Tensor) -> torch.Tensor:
        """The actor's first ``Linear + activation`` (``mlp[0:2]``) on its MLP input ``latent (N, D)``."""
        return self.actor.mlp[1](self.actor.mlp[0](latent))

    def forward(self, obs: TensorDict) -> torch.Tensor:
        """Predicted auxiliary observation ``(B, aux_dim)``."""
        return self.head(self.shared_features(obs))


class Discriminator(nn.Module):
    """``D(s_{t-S+1:t}, a_t)`` -> logit ``(B,)``; ``sigmoid(logit)`` = P(action is the teacher's).

    The state history is normalised by a running mean/std (updated from rollouts only).

    The first layer is evaluated factorised, ``z1 = W_s s_n + (W_a a + b)``: the state part
    (CASBOT SE: ``(B, 2600) x (2600, 256)``, almost all of the discriminator's FLOPs) is computed once per
    batch by :meth:`state_projection` and shared by the teacher's and the student's action
    (:meth:`logits_from_projection`); :meth:`input_grad_sq_norm` gives the gradient penalty
    ``||d l / d x||^2`` through ``g = d l / d z1`` as ``g^T (W1 W1^T) g`` instead of forming the
    ``(B, 2612)`` input gradient. Both are exact rewrites of the plain MLP on ``[s_n, a]``
    (``forward`` = ``mlp(cat(s_n, a))``, tested); parameters and state dict are the plain MLP's.
    """

    def __init__(self, state_dim: int, action_dim: int, hidden_dims: list[int], activation: str = "elu"):
        super().__init__()
        self.state_dim = state_dim
        self.action_dim = action_dim
        self.state_normalizer = EmpiricalNormalization(state_dim)
        self.mlp = MLP(state_dim + action_dim, 1, hidden_dims, activation)

    def forward(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Logit ``(B,)`` of states ``(B, state_dim)`` and actions ``(B, action_dim)``."""
        return self.logits_from_projection(self.state_projection(state), action)[0]

    def state_projection(self, state: torch.Tensor) -> torch.Tensor:
        """``W_s normalise(state)`` ``(B, H1)``: the first layer's state part, without bias."""
        return F.linear(self.state_normalizer(state), self.mlp[0].weight[:, : self.state_dim])

    def logits_from_projection(
        self, proj: torch.Tensor, action: torch.Tensor, detach_params: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Logit ``(B,)`` and first-layer pre-activation ``z1 (B, H1)`` from ``proj`` and ``action``.

        ``detach_params`` evaluates with the parameters detached: the gradient then reaches the
        inputs only (the student's adversarial loss needs d l / d a, not the discriminator's
        weight gradients).
        """
        first = self.mlp[0]
        w_a, b = first.weight[:, self.state_dim :], first.bias
        if detach_params:
            w_a, b = w_a.detach(), b.detach()
        z1 = proj + F.linear(action, w_a, b)
        x = z1
        for m in list(self.mlp)[1:]:
            if detach_params and isinstance(m, nn.Linear):
                x = F.linear(x, m.weight.detach(), m.bias.detach())
            else:
                x = m(x)
        return x.squeeze(-1), z1

    def input_grad_sq_norm(self, logits: torch.Tensor, z1: torch.Tensor) -> torch.Tensor:
        """``||d logits.sum() / d x_i||^2`` per row ``i`` of ``z1 (B, H1)``, ``x = [s_n, a]``: ``(B,)``.

        With ``g = d l / d z1``, ``d l / d x = W1^T g`` and ``||W1^T g||^2 = g^T (W1 W1^T) g``
        (``(H1, H1)`` instead of ``(H1, state_dim + action_dim)`` per sample). Differentiable
        (``create_graph``) in the discriminator's parameters. Rows that ``logits`` does not depend on
        get 0.
        """
        (g,) = torch.autograd.grad(logits.sum(), z1, create_graph=True)
        with torch.autocast(device_type=g.device.type, enabled=False):  # float32 under bf16 autocast
            w = self.mlp[0].weight.float()
            g = g.float()
            return ((g @ (w @ w.T)) * g).sum(dim=-1)

    def logits_from_input(self, x: torch.Tensor) -> torch.Tensor:
        """Logit of an already normalised, concatenated input ``(B, state_dim + action_dim)``."""
        return self.mlp(x).squeeze(-1)

    def normalized_input(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.state_normalizer(state), action], dim=-1)

    def weight_sq_mean(self) -> torch.Tensor:
        """Sum over linear layers of the mean squared weight (the L2 term, see ``TMPStudent``)."""
        terms = [m.weight.square().mean() for m in self.mlp.modules() if isinstance(m, nn.Linear)]
        return torch.stack(terms).sum()
