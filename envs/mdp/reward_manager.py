"""The reward table of N worlds: active terms, weights, the clip at zero and the episode sums.

``RewardManager`` owns what the step needs to turn the term functions of ``envs.mdp.rewards``
(each ``fn(env, **params) -> (N,)``) into one reward per world: the active terms (non-zero
weight) and their weights (times the control dt under ``scale_by_dt``), the ``only_positive``
clip with the terms added after it, the per-term episode sums and the last finished episode's
per-second means, and the shares of worlds the clip sent to 0. All updates are in place and
masked (the env's step is one CUDA graph).
"""

from __future__ import annotations

from typing import Any

import torch

from envs.config import RewardsCfg, RewardTerm
from envs.mdp import rewards as R

CLIP_SHARE_TERM = "contact_forces"
"""The term whose share of the clipped steps is logged (``/rew/clipped_by_contact_forces``)."""


class RewardManager:
    """Reward terms of ``cfg`` (``envs.config.RewardsCfg``) for ``num_envs`` worlds, control step ``dt``.

    ``dof_names``: the leg joints in action order (term params that name joints are checked here,
    not at the first step)."""

    def __init__(self, cfg: RewardsCfg, dof_names: tuple[str, ...], dt: float, num_envs: int, device: torch.device):
        self.cfg = cfg
        self.num_envs = num_envs
        self.device = device
        self.terms: dict[str, RewardTerm] = cfg.terms()
        for t in self.terms.values():
            if t.params.get("joints") is not None:
                R.joint_mask(tuple(dof_names), tuple(t.params["joints"]), str(device))
        names = list(self.terms)
        self.names = names
        n = num_envs
        self.sums = torch.zeros(len(names), n, device=device)
        """``(terms, N)`` each term's weighted sum over the running episode (all terms, by ``names``)."""
        self.last_means = torch.zeros(len(names), n, device=device)
        """``(terms, N)`` each term's per-second mean over the world's last finished episode."""
        self.episode_sums = {k: self.sums[i] for i, k in enumerate(names)}
        self.last_episode_means = {k: self.last_means[i] for i, k in enumerate(names)}
        self.has_finished_episode = torch.zeros(n, dtype=torch.bool, device=device)
        scale = dt if cfg.scale_by_dt else 1.0
        self.step_scale = scale
        """What a weight is multiplied by per step (the control dt under ``scale_by_dt``, else 1)."""
        active = [(i, t) for i, t in enumerate(self.terms.values()) if t.weight != 0.0]
        self.active_terms = [t for _, t in active]
        self.active_names = [names[i] for i, _ in active]
        """Names of the terms with a non-zero weight: the rows of :meth:`breakdown`."""
        self._active_rows = torch.tensor([i for i, _ in active], dtype=torch.long, device=device)
        self._active_weights = torch.tensor([t.weight * scale for t in self.active_terms], device=device)
        after = [k for k, t in enumerate(self.active_terms) if t.after_clip]
        self._after_clip_rows = torch.tensor(after, dtype=torch.long, device=device) if after else None
        """Rows of :meth:`breakdown` summed after the ``only_positive`` clip (None: no such term)."""
        self._before_clip_rows = torch.tensor(
            [k for k in range(len(self.active_terms)) if k not in after], dtype=torch.long, device=device
        )
        self.clipped_fraction = torch.zeros((), device=device)
        """Share of worlds whose summed reward was negative this step and clipped to 0 (``only_positive``)."""
        self.clipped_by_contact = torch.zeros((), device=device)
        """Share of worlds clipped this step whose sum without the contact-force term is >= 0: the
        steps that penalty alone sends to 0."""
        self._contact_row = self.active_names.index(CLIP_SHARE_TERM) if CLIP_SHARE_TERM in self.active_names else None

    def yaw_filter_s(self) -> float:
        """Time constant [s] of the filtered yaw rate the active terms read (their ``needs``
        declaration names the parameter; the largest of them), 0 when none does."""
        out = 0.0
        for name, t in zip(self.active_names, self.active_terms, strict=True):
            param = getattr(t.func, "needs", {}).get("yaw_rate_filtered")
            if param is None:
                continue
            value = float(t.params.get(param, 0.0))
            if not value >= 0:
                raise ValueError(f"rewards.{name}.params.{param} must be >= 0 (0 = off), got {value}")
            out = max(out, value)
        return out

    def needs(self, state: str) -> bool:
        """Whether an active term reads ``state`` (its ``needs`` declaration names it), state the
        env keeps only on request (``"foot_mode_time"``, ``"foot_xy_vel"``)."""
        return any(state in getattr(t.func, "needs", {}) for t in self.active_terms)

    def max_per_s(self, name: str, dt: float) -> float:
        """The largest per-second episode mean of term ``name`` (a kernel term at its maximum 1)."""
        return self.terms[name].weight * self.step_scale / dt

    def breakdown(self, env: Any) -> torch.Tensor:
        """Weighted terms of ``env``'s current state ``(K, N)``, one row per ``active_names``: weight x
        term (x dt under ``scale_by_dt``), NaN/inf set to 0."""
        r = torch.stack([t.func(env, **t.params) for t in self.active_terms])  # (K, N)
        return torch.nan_to_num(r * self._active_weights[:, None], nan=0.0, posinf=0.0, neginf=0.0)

    def compute(self, env: Any, exclude: torch.Tensor | None = None) -> torch.Tensor:
        """The step's reward ``(N,)``; adds each term to its episode sum. Worlds in ``exclude (N,)``
        (faults) get 0 for every term. Terms with ``after_clip`` are added after the
        ``only_positive`` clip of the others' sum."""
        if not self.active_terms:
            return torch.zeros(self.num_envs, device=self.device)
        r = self.breakdown(env)
        if exclude is not None:
            r = r.masked_fill(exclude[None, :], 0.0)
        self.sums.index_add_(0, self._active_rows, r)
        if self._after_clip_rows is None:
            total, after = r.sum(dim=0), None
        else:
            total, after = r[self._before_clip_rows].sum(dim=0), r[self._after_clip_rows].sum(dim=0)
        if self.cfg.only_positive:
            clipped = total < 0.0
            self.clipped_fraction.copy_(clipped.float().mean())
            if self._contact_row is not None:
                by_contact = clipped & (total - r[self._contact_row] >= 0.0)
                self.clipped_by_contact.copy_(by_contact.float().mean())
            total = total.clamp(min=0.0)
        return total if after is None else total + after

    def end_episodes(self, dones: torch.Tensor, secs: torch.Tensor) -> None:
        """The worlds in ``dones (N,)`` store their sums over ``secs (N,)`` as their last episode's
        per-second means and restart their sums."""
        self.last_means.copy_(torch.where(dones, self.sums / secs, self.last_means))
        self.sums.masked_fill_(dones, 0.0)
        self.has_finished_episode |= dones

    def mean_of_finished(self) -> torch.Tensor:
        """``(terms,)`` the per-second means of the last episodes, averaged over the worlds that
        have finished one (the ``/rew/<term>`` logs)."""
        done = self.has_finished_episode.float()
        return (self.last_means * done).sum(dim=1) / done.sum().clamp(min=1.0)
