"""Pushes: the randomization table's disturbance as a base wrench held for a short time.

``Pushes`` owns each world's push timer, the wrench being applied and how long it still lasts.
Every ``push_interval_s`` a world draws a velocity change U[-v, v] (x, y) and an angular one
U[-w, w] (3 axes) and applies them as a base force (mass x dv / duration) and torque
(inertia x dw / duration) for ``push_duration_s``; that wrench is also the privileged
"disturbance" observation. Masked in-place tensor ops (the env's step is one CUDA graph).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from envs.mdp import randomization as dr

if TYPE_CHECKING:
    from cfg.casbot import RandomizationCfg


class Pushes:
    """Push state of ``num_envs`` worlds (``cfg``: ``cfg.casbot.RandomizationCfg``), control step ``dt``."""

    def __init__(self, cfg: RandomizationCfg, num_envs: int, dt: float, device: torch.device):
        self.cfg = cfg
        self.dt = dt
        self.num_envs = num_envs
        self.device = device
        self.enabled = cfg.enabled and cfg.push_robots
        self.timer = torch.zeros(num_envs, device=device)
        """``(N,)`` seconds since the last push started [s]."""
        self.wrench = torch.zeros(num_envs, 6, device=device)
        """``(N, 6)`` the base force [N] and torque [Nm] being applied (world frame, at the COM)."""
        self.remaining = torch.zeros(num_envs, device=device)
        """``(N,)`` how long the current push still lasts [s]."""

    def step(self, total_mass: torch.Tensor, base_inertia: torch.Tensor) -> torch.Tensor:
        """Advance one control step: start the due pushes, end the finished ones. ``total_mass (N,)``
        [kg], ``base_inertia (3,)`` [kg m^2]; returns the wrench ``(N, 6)`` to apply this step."""
        if not self.enabled:
            return self.wrench
        r, n, dev = self.cfg, self.num_envs, self.device
        self.timer += self.dt
        start = self.timer >= r.push_interval_s
        dur = r.push_duration_s
        dv = dr.uniform(-r.push_vel_xy[1], r.push_vel_xy[1], (n, 2), dev)
        dw = dr.uniform(-r.push_ang_vel[1], r.push_ang_vel[1], (n, 3), dev)
        force = torch.cat([total_mass[:, None] * dv / dur, torch.zeros(n, 1, device=dev)], dim=-1)
        torque = base_inertia * dw / dur
        self.wrench.copy_(torch.where(start[:, None], torch.cat([force, torque], dim=-1), self.wrench))
        self.remaining.masked_fill_(start, dur)
        self.timer.masked_fill_(start, 0.0)
        self.wrench.mul_((self.remaining > 0)[:, None])
        self.remaining.sub_(self.dt).clamp_(min=0.0)
        return self.wrench

    def reset(self, mask: torch.Tensor) -> None:
        """No push on the worlds in ``mask (N,)``, and their timers restart."""
        self.timer.masked_fill_(mask, 0.0)
        self.remaining.masked_fill_(mask, 0.0)
        self.wrench.masked_fill_(mask[:, None], 0.0)
