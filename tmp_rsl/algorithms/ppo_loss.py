"""The clipped PPO loss of one mini-batch, shared by the algorithms that add their own loss terms.

rsl-rl's ``PPO.update`` has no hook for extra loss terms, so ``TMPStudent`` and ``ROA`` run their
own mini-batch loop around :func:`ppo_minibatch_losses`, which reproduces rsl-rl 5.5.1's PPO terms
(adaptive learning rate from the KL — averaged over ranks and set by rank 0 under multi-GPU, as
rsl-rl does — clipped surrogate, clipped value loss, entropy). :func:`autocast` honours rsl-rl's
``use_mixed_precision`` (bfloat16) for the forward passes and losses of those loops.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from rsl_rl.algorithms import PPO


@dataclass
class PPOTerms:
    surrogate: torch.Tensor
    value_loss: torch.Tensor
    entropy: torch.Tensor
    mean_actions: torch.Tensor
    """Deterministic actions of the actor on the batch ``(B, A)`` (with gradient)."""

    def loss(self, alg: PPO) -> torch.Tensor:
        return self.surrogate + alg.value_loss_coef * self.value_loss - alg.entropy_coef * self.entropy


def autocast(alg):
    """bfloat16 autocast for the loss computation when ``alg.use_mixed_precision`` (rsl-rl's flag)."""
    return torch.amp.autocast(
        device_type=torch.device(alg.device).type,
        enabled=bool(getattr(alg, "use_mixed_precision", False)),
        dtype=torch.bfloat16,
        cache_enabled=not getattr(alg, "graph_update_active", False),  # no cast cache inside CUDA graphs
    )


def adam(params, lr: float, device, capturable: bool = False) -> torch.optim.Adam:
    """Adam as rsl-rl builds it, with the fused (single-kernel) step on CUDA; ``capturable`` keeps
    its step counters on the device so the step can be captured in a CUDA graph."""
    cuda = torch.device(device).type == "cuda"
    return torch.optim.Adam(params, lr=lr, fused=cuda, capturable=capturable and cuda)


def adapt_learning_rate(alg: PPO, old_params, new_params) -> None:
    """rsl-rl's KL-adaptive learning rate (rank-averaged KL, rank 0 decides, broadcast)."""
    with torch.no_grad():
        kl = alg.actor.get_kl_divergence(old_params, new_params).mean()
        if alg.is_multi_gpu:
            torch.distributed.all_reduce(kl, op=torch.distributed.ReduceOp.SUM)
            kl /= alg.gpu_world_size
        if alg.gpu_global_rank == 0:
            if kl > alg.desired_kl * 2.0:
                alg.learning_rate = max(1e-5, alg.learning_rate / 1.5)
            elif 0.0 < kl < alg.desired_kl / 2.0:
                alg.learning_rate = min(1e-2, alg.learning_rate * 1.5)
        if alg.is_multi_gpu:
            lr = torch.tensor(alg.learning_rate, device=alg.device)
            torch.distributed.broadcast(lr, src=0)
            alg.learning_rate = float(lr)
        for g in alg.optimizer.param_groups:
            g["lr"] = alg.learning_rate


def ppo_minibatch_losses(alg: PPO, batch, actor_forward=None) -> PPOTerms:
    """PPO terms of ``batch`` (an rsl-rl ``RolloutStorage.Batch``); adapts ``alg.learning_rate``.

    ``actor_forward(obs)`` may replace ``alg.actor(obs, stochastic_output=True)`` (it must update
    the actor's distribution the same way), e.g. to keep intermediate features for another head.
    """
    obs = batch.observations
    if actor_forward is None:
        alg.actor(obs, stochastic_output=True)
    else:
        actor_forward(obs)
    mean_actions = alg.actor.output_mean
    log_prob = alg.actor.get_output_log_prob(batch.actions)
    values = alg.critic(obs)
    entropy = alg.actor.output_entropy
    params = alg.actor.output_distribution_params

    if alg.desired_kl is not None and alg.schedule == "adaptive":
        adapt_learning_rate(alg, batch.old_distribution_params, params)

    adv = batch.advantages.squeeze(-1)
    if getattr(alg, "normalize_advantage_per_mini_batch", False):
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    ratio = torch.exp(log_prob - batch.old_actions_log_prob.squeeze(-1))
    surrogate = torch.max(-adv * ratio, -adv * ratio.clamp(1.0 - alg.clip_param, 1.0 + alg.clip_param)).mean()
    if alg.use_clipped_value_loss:
        v_clip = batch.values + (values - batch.values).clamp(-alg.clip_param, alg.clip_param)
        value_loss = torch.max((values - batch.returns).pow(2), (v_clip - batch.returns).pow(2)).mean()
    else:
        value_loss = (batch.returns - values).pow(2).mean()
    return PPOTerms(surrogate, value_loss, entropy.mean(), mean_actions)
