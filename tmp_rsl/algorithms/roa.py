"""Regularized Online Adaptation (ROA; Fu, Cheng, Pathak, "Deep Whole-Body Control", CoRL 2022 —
the paper's ref. [20]) as a PPO plugin.

The actor (:class:`tmp_rsl.models.ROAActor`) has a privileged encoder ``mu(privileged) -> z_priv``
and an adaptation module ``phi(proprio history) -> z_hist`` feeding one policy MLP. Per mini-batch::

    L_ppo   = L_clip + lambda_v L_v - lambda_e L_e + lambda_reg(it) * || z_priv - sg(z_hist) ||^2
    L_adapt = || sg(z_priv) - z_hist ||^2          (own optimiser: phi is trained jointly)

Schedule (the public Extreme-Parkour implementation of ROA, Cheng et al. 2023, which the TMP paper's
"setup from [20]" most likely follows; all three are config values):

- ``priv_reg_coef_schedule = (0.0, 0.1, 2000, 3000)``: ``lambda_reg`` is 0.0 until update 2000, rises
  linearly to 0.1 at update 3000 and stays there;
- ``dagger_update_freq = 20``: every 20th iteration (0, 20, 40, ...) the rollout *and* its PPO
  update act on ``z_hist`` instead of ``z_priv`` (the periodic switch to the adapted latent, which
  puts the adaptation module's own state distribution into its training data — DAgger-style);
- deployment (eval mode, export) always acts on ``z_hist``: no privileged input.
"""

from __future__ import annotations

from itertools import chain

import torch
import torch.nn as nn
from rsl_rl.algorithms import PPO

from tmp_rsl.algorithms.ppo_loss import adam, autocast, ppo_minibatch_losses
from tmp_rsl.models import ROAActor


def linear_schedule(it: int, schedule: tuple[float, float, float, float]) -> float:
    """``(v0, v1, start, end)``: ``v0`` before ``start``, linear to ``v1`` at ``end``, then ``v1``."""
    v0, v1, start, end = schedule
    if it <= start:
        return float(v0)
    if it >= end:
        return float(v1)
    return float(v0 + (v1 - v0) * (it - start) / (end - start))


class ROA(PPO):
    """PPO + ROA latent regularisation + jointly trained adaptation module (see the module docstring)."""

    def __init__(
        self,
        actor: ROAActor,
        critic,
        storage,
        priv_reg_coef_schedule: tuple[float, float, float, float] | list[float] = (0.0, 0.1, 2000, 3000),
        dagger_update_freq: int = 20,
        adaptation_learning_rate: float = 1e-3,
        **ppo_kwargs,
    ) -> None:
        if not isinstance(actor, ROAActor):
            raise TypeError(f"ROA needs a tmp_rsl.models:ROAActor actor, got {type(actor).__name__}")
        if dagger_update_freq < 1:
            raise ValueError(f"dagger_update_freq must be >= 1, got {dagger_update_freq}")
        if len(priv_reg_coef_schedule) != 4 or priv_reg_coef_schedule[3] < priv_reg_coef_schedule[2]:
            raise ValueError(
                f"priv_reg_coef_schedule must be (v0, v1, start, end) with end >= start: {priv_reg_coef_schedule}"
            )
        super().__init__(actor, critic, storage, **ppo_kwargs)
        self.priv_reg_coef_schedule = tuple(float(v) for v in priv_reg_coef_schedule)
        self.dagger_update_freq = dagger_update_freq
        adapt = set(map(id, self.actor.adaptation.parameters()))
        policy_params = [p for p in self.actor.parameters() if id(p) not in adapt]
        self.optimizer = adam(chain(policy_params, self.critic.parameters()), self.learning_rate, self.device)
        self.adapt_optimizer = adam(self.actor.adaptation.parameters(), adaptation_learning_rate, self.device)
        self.num_updates = 0
        self._set_rollout_latent()

    def _set_rollout_latent(self) -> None:
        self.actor.use_adapted = self.num_updates % self.dagger_update_freq == 0

    @property
    def priv_reg_coef(self) -> float:
        return linear_schedule(self.num_updates, self.priv_reg_coef_schedule)

    def update(self) -> dict[str, float]:
        coef = self.priv_reg_coef
        sums: dict[str, torch.Tensor] = {}

        def add(k: str, v: torch.Tensor) -> None:
            sums[k] = sums.get(k, 0.0) + v.detach()

        for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs):
            with autocast(self):
                ppo = ppo_minibatch_losses(self, batch)
                z_priv, z_hist = self.actor.latents(batch.observations)
                reg = (z_priv - z_hist.detach()).float().square().sum(dim=-1).mean()
                loss = ppo.loss(self) + coef * reg
            self.optimizer.zero_grad()
            loss.backward()
            if self.is_multi_gpu:
                self.reduce_parameters()
            nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
            nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
            self.optimizer.step()

            with autocast(self):
                z_hist = self.actor.latents(batch.observations)[1]
                adapt_loss = (z_priv.detach() - z_hist).float().square().sum(dim=-1).mean()
            self.adapt_optimizer.zero_grad()
            adapt_loss.backward()
            if self.is_multi_gpu:
                from rsl_rl.utils import reduce_gradients_in_buckets

                reduce_gradients_in_buckets(
                    self.actor.adaptation.parameters(), self.gpu_world_size, self.grad_reduce_bucket_mb
                )
            nn.utils.clip_grad_norm_(self.actor.adaptation.parameters(), self.max_grad_norm)
            self.adapt_optimizer.step()
            self.optimizer.zero_grad()  # the adaptation backward must not leak into the next PPO step

            add("value", ppo.value_loss)
            add("surrogate", ppo.surrogate)
            add("entropy", ppo.entropy)
            add("priv_reg", reg)
            add("adaptation", adapt_loss)

        flat_obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(flat_obs)
        self.critic.update_normalization(flat_obs)
        n = self.num_learning_epochs * self.num_mini_batches
        out = {k: float(v / n) for k, v in sums.items()}
        out["priv_reg_coef"] = coef
        out["adapted_rollout"] = float(self.actor.use_adapted)
        self.storage.clear()
        self.num_updates += 1
        self._set_rollout_latent()
        return out

    def eval_mode(self) -> None:
        super().eval_mode()  # ROAActor acts on z_hist in eval mode

    def save(self) -> dict:
        d = super().save()
        d["adapt_optimizer_state_dict"] = self.adapt_optimizer.state_dict()
        d["roa_num_updates"] = self.num_updates
        return d

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        it = super().load(loaded_dict, load_cfg, strict)
        if "adapt_optimizer_state_dict" in loaded_dict and (load_cfg is None or load_cfg.get("optimizer", True)):
            self.adapt_optimizer.load_state_dict(loaded_dict["adapt_optimizer_state_dict"])
        self.num_updates = int(loaded_dict.get("roa_num_updates", 0))
        self._set_rollout_latent()
        return it
