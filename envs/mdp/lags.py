"""The randomization table's lags: each world's action, motor, action-observation and IMU delays,
and the histories they read from.

Actions are kept at control rate, motor (joint position and velocity) and IMU (base orientation and
angular velocity) snapshots at physics rate, each in a ``LagBuffer`` long enough for the table's
longest lag. All state is persistent device tensors updated in place (the env's step is one CUDA
graph).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from envs.mdp import randomization as dr
from envs.mdp.buffers import LagBuffer

if TYPE_CHECKING:
    from envs.config import RandomizationCfg


@dataclass(frozen=True)
class Sensed:
    """What the robot's sensors report, each lagged by its world's draw."""

    dof_pos: torch.Tensor
    """``(N, J)`` joint positions [rad]."""
    dof_vel: torch.Tensor
    """``(N, J)`` joint velocities [rad/s]."""
    base_ang_vel: torch.Tensor
    """``(N, 3)`` base angular velocity [rad/s] (body frame)."""
    base_quat: torch.Tensor
    """``(N, 4)`` base orientation (w, x, y, z)."""
    last_actions: torch.Tensor
    """``(N, J)`` the action the policy sees as its last one."""


class Lags:
    """Lags and histories of ``num_envs`` worlds (``cfg``: ``envs.config.RandomizationCfg``).

    ``sim_dt`` [s] is the physics step, ``decimation`` the physics steps per control step;
    ``leg_qpos_ids``, ``leg_dof_ids`` ``(J,)`` the leg joints' qpos and dof addresses. The four
    lags (``envs.mdp.randomization.LAG_ROWS``) are ``(N,)`` long tensors in physics steps, which
    ``envs.mdp.randomization.sample`` writes in place.
    """

    def __init__(
        self,
        cfg: RandomizationCfg,
        sim_dt: float,
        decimation: int,
        leg_qpos_ids: torch.Tensor,
        leg_dof_ids: torch.Tensor,
        num_envs: int,
        device: torch.device,
    ):
        n, dev = num_envs, device
        self.num_envs, self.device = n, dev
        self.num_joints = j = len(leg_qpos_ids)
        self.leg_qpos_ids, self.leg_dof_ids = leg_qpos_ids, leg_dof_ids
        self.dec = dec = decimation
        self.action_lag = torch.zeros(n, dtype=torch.long, device=dev)
        """``(N,)`` physics steps between a policy action and the motors applying it."""
        self.obs_motor_lag = torch.zeros_like(self.action_lag)
        """``(N,)`` physics steps by which the joint readings lag."""
        self.obs_action_lag = torch.zeros_like(self.action_lag)
        """``(N,)`` physics steps by which the observed last action lags."""
        self.obs_imu_lag = torch.zeros_like(self.action_lag)
        """``(N,)`` physics steps by which the IMU readings lag."""
        self._substeps = torch.arange(dec, device=dev)
        # longest lags in physics steps (the table counts in steps of cfg.lag_step_s)
        lag_max = {k: dr.lag_physics_steps(getattr(cfg, k)[1], cfg.lag_step_s, sim_dt) for k in dr.LAG_ROWS}
        self.action_hist = LagBuffer(math.ceil(lag_max["action_lag"] / dec) + 2, n, j, dev)
        self.obs_action_hist = LagBuffer(math.ceil(lag_max["obs_action_lag"] / dec) + 2, n, j, dev)
        snap_len = max(lag_max["obs_motor_lag"], lag_max["obs_imu_lag"]) + dec + 1
        self.motor_hist = LagBuffer(snap_len, n, 2 * j, dev)  # q, qd
        self.imu_hist = LagBuffer(snap_len, n, 7, dev)  # quat, ang vel

    def push_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """Record this control step's ``actions (N, J)``; returns the action each physics substep
        applies, ``(decimation, N, J)``: substep k applies the action issued ceil((L - k) / dec)
        control steps ago (L: the world's ``action_lag``)."""
        self.action_hist.push(actions)
        self.obs_action_hist.push(actions)
        # all substeps at once: delays (dec, N)
        lag = self.action_lag[None, :] - self._substeps[:, None] + self.dec - 1
        delay = torch.div(lag, self.dec, rounding_mode="floor").clamp(min=0)
        return self.action_hist.get_many(delay)

    def push_snapshots(self, snap_qpos: torch.Tensor, snap_qvel: torch.Tensor) -> None:
        """Record the physics substeps' states, ``snap_qpos (dec, N, nq)``, ``snap_qvel (dec, N, nv)``."""
        ids, dofs = self.leg_qpos_ids, self.leg_dof_ids
        self.motor_hist.push(torch.cat([snap_qpos[:, :, ids], snap_qvel[:, :, dofs]], dim=-1))
        self.imu_hist.push(torch.cat([snap_qpos[:, :, 3:7], snap_qvel[:, :, 3:6]], dim=-1))

    def reset(self, mask: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """The worlds in ``mask (N,)`` start over: no past actions, every snapshot their state
        ``qpos (N, nq)``, ``qvel (N, nv)``."""
        zeros_a = torch.zeros(self.num_envs, self.num_joints, device=self.device)
        self.action_hist.fill(mask, zeros_a)
        self.obs_action_hist.fill(mask, zeros_a)
        self.motor_hist.fill(mask, torch.cat([qpos[:, self.leg_qpos_ids], qvel[:, self.leg_dof_ids]], dim=-1))
        self.imu_hist.fill(mask, torch.cat([qpos[:, 3:7], qvel[:, 3:6]], dim=-1))

    def sensed(self) -> Sensed:
        """The lagged readings of every world (:class:`Sensed`)."""
        motor = self.motor_hist.get(self.obs_motor_lag)
        imu = self.imu_hist.get(self.obs_imu_lag)
        # the observed action: the one issued ceil(L / dec) - 1 control steps ago (0: this step's)
        act_delay = (torch.div(self.obs_action_lag + self.dec - 1, self.dec, rounding_mode="floor") - 1).clamp(min=0)
        j = self.num_joints
        return Sensed(motor[:, :j], motor[:, j:], imu[:, 4:7], imu[:, :4], self.obs_action_hist.get(act_delay))
