"""Events on the worlds: pushes (the randomization table's disturbance, a base wrench held for a
short time) and spawn poses.

``Pushes`` owns each world's push timer, the wrench being applied and how long it still lasts.
Every ``push_interval_s`` a world draws a velocity change U[-v, v] (x, y) and an angular one
U[-w, w] (3 axes) and applies them as a base force (mass x dv / duration) and torque
(inertia x dw / duration) for ``push_duration_s``; that wrench is also the privileged
"disturbance" observation. Masked in-place tensor ops (the env's step is one CUDA graph).
"""

from __future__ import annotations

import math

import torch

from envs.config import RandomizationCfg
from envs.mdp import randomization as dr
from envs.mdp.math import quat_from_yaw


class Pushes:
    """Push state of ``num_envs`` worlds (``cfg``: ``envs.config.RandomizationCfg``), control step ``dt``."""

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


SPAWN_LIFT = 0.02
"""Height [m] of a spawned base above the keyframe's height over the ground below it."""


def spawn_qpos(default_qpos: torch.Tensor, origins_xy: torch.Tensor, spawn_xy_range: float, height_at) -> torch.Tensor:
    """``(N, nq)`` spawn poses: the standing keyframe at each block centre ``origins_xy (N, 2)`` plus
    a uniform offset of up to ``spawn_xy_range`` per axis, ``SPAWN_LIFT`` above the keyframe's
    height over the ground there (``height_at``: ``(N, 2) -> (N,)``), at a uniform random yaw."""
    n, dev = origins_xy.shape[0], origins_xy.device
    r = spawn_xy_range
    qpos = default_qpos.expand(n, -1).clone()
    qpos[:, 0:2] = origins_xy + dr.uniform(-r, r, (n, 2), dev)
    qpos[:, 2] = height_at(qpos[:, 0:2]) + default_qpos[2] + SPAWN_LIFT
    qpos[:, 3:7] = quat_from_yaw(dr.uniform(-math.pi, math.pi, (n,), dev))
    return qpos
