"""Observation groups of N worlds, built from named components in the layout's order.

``ObservationManager`` owns the frame stacks of the groups, the sensor-noise std of each proprio
entry, the height-scan points and the clean-up of every frame (NaN/inf to 0 or the clip, then the
clip). ``parts`` names each frame's components from the env's state (``envs.mdp.layout`` names
and orders them: the one table that ``policy.json`` and the deploy side read too); ``build``
concatenates them in the layout's order, so no component's position is written down twice:

- ``policy``: the sensed proprio frame (lagged, plus sensor noise), ``proprio_frames`` stacked
- ``privileged``: the privileged frame, ``privileged_frames`` stacked
- ``critic`` / ``disc_state``: the true proprio frame, then the privileged one
- ``aux``: the components of ``layout.aux``, taken from the true proprio and privileged frames
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from tensordict import TensorDict
from torch.profiler import record_function

from envs.config import ObservationsCfg
from envs.mdp.buffers import FrameStack
from envs.mdp.layout import ObsLayout
from envs.mdp.math import euler_xyz_from_quat, rotate_xy_by_yaw

if TYPE_CHECKING:
    from envs.locomotion_env import CasbotLocomotionEnv
    from envs.terrain import TorchTerrain

OBSERVATION_GROUPS = ("policy", "privileged", "critic", "aux", "disc_state")

Parts = dict[str, torch.Tensor]
"""Named components of one frame, each ``(N, width)``."""


def frame(spans: dict[str, tuple[int, int]], parts: Parts) -> torch.Tensor:
    """The components of ``parts`` concatenated in the order of ``spans`` (a layout section),
    ``(N, width)``; a missing component or a width other than the layout's is an error."""
    out = []
    for key, (a, b) in spans.items():
        if key not in parts:
            raise KeyError(f"observation component {key!r} of the layout was not provided")
        x = parts[key]
        if x.shape[-1] != b - a:
            raise ValueError(f"observation component {key!r} has width {x.shape[-1]}, the layout {b - a}")
        out.append(x)
    return torch.cat(out, dim=-1)


class ObservationManager:
    """The observation groups of ``num_envs`` worlds (``cfg``: ``envs.config.ObservationsCfg``)."""

    def __init__(
        self, cfg: ObservationsCfg, layout: ObsLayout, num_envs: int, base_height_target: float, device: torch.device
    ):
        self.cfg = cfg
        self.layout = layout
        self.num_envs = num_envs
        self.device = device
        self.groups = set(cfg.groups)
        unknown = self.groups - set(OBSERVATION_GROUPS)
        if unknown:
            raise ValueError(f"unknown observation groups {sorted(unknown)} in cfg.observations.groups")
        n, lay = num_envs, layout
        self.stack_policy = FrameStack(cfg.proprio_frames, n, lay.proprio_dim, device)
        self.stack_priv = FrameStack(cfg.privileged_frames, n, lay.privileged_dim, device)
        self.stack_critic = FrameStack(cfg.critic_frames, n, lay.state_dim, device)
        self.stack_disc = FrameStack(cfg.disc_frames, n, lay.state_dim, device) if "disc_state" in self.groups else None
        self.command_scale = torch.tensor(cfg.command_scale, dtype=torch.float32, device=device)
        """``(3,)`` scales of vx, vy, yaw rate in the command component."""
        nz = cfg.noise
        noise = torch.zeros(lay.proprio_dim)
        for key, std in (  # sensor noise std per proprio entry, in observation units
            ("dof_pos", nz.dof_pos * cfg.dof_pos_scale),
            ("dof_vel", nz.dof_vel * cfg.dof_vel_scale),
            ("base_ang_vel", nz.ang_vel * cfg.ang_vel_scale),
            ("euler", nz.euler),
        ):
            a, b = lay.proprio[key]
            noise[a:b] = std * nz.level
        self.proprio_noise_std = noise.to(device)
        gx = torch.linspace(*cfg.height_map_x[:2], cfg.height_map_x[2], device=device)
        gy = torch.linspace(*cfg.height_map_y[:2], cfg.height_map_y[2], device=device)
        mx, my = torch.meshgrid(gx, gy, indexing="ij")
        self.height_points = torch.stack([mx.reshape(-1), my.reshape(-1)], dim=-1)
        """``(H, 2)`` the scan points in the yaw-aligned base frame [m], x-major."""
        offset = cfg.height_map_offset
        self.height_map_offset = float(base_height_target if offset is None else offset)
        """Height-scan offset [m] (``observations.height_map_offset``, else the robot's base height target)."""

    def height_scan(self, base_pos: torch.Tensor, yaw: torch.Tensor, terrain: TorchTerrain) -> torch.Tensor:
        """``(N, H)`` base height above the terrain at each scan point (yaw-aligned) minus the offset,
        clipped to [-1, 1]; ``base_pos (N, 3)``, ``yaw (N,)``."""
        with record_function("env/observations/height_map"):
            pts = rotate_xy_by_yaw(self.height_points.expand(self.num_envs, -1, -1), yaw) + base_pos[:, None, :2]
            h = terrain.height_at(pts)
            return (base_pos[:, 2:3] - h - self.height_map_offset).clamp(-1.0, 1.0)

    def parts(self, env: CasbotLocomotionEnv, reset: torch.Tensor) -> tuple[Parts, Parts, Parts]:
        """The components of the sensed proprio frame (what the robot's sensors report, lagged:
        ``env.lags``), of the true proprio frame and of the privileged frame, from ``env``'s state
        this step; ``reset (N,)`` worlds report no contact phase."""
        o = self.cfg
        clock = env.gait_clock
        cmd = env.commands * self.command_scale
        q0 = env.default_dof_pos

        def proprio(q, qd, w, eul, a) -> Parts:
            return {
                "clock": clock,
                "command": cmd,
                "last_actions": a,
                "dof_pos": (q - q0) * o.dof_pos_scale,
                "dof_vel": qd * o.dof_vel_scale,
                "base_ang_vel": w * o.ang_vel_scale,
                "euler": eul,
            }

        s = env.lags.sensed()
        sensed = proprio(s.dof_pos, s.dof_vel, s.base_ang_vel, euler_xyz_from_quat(s.base_quat), s.last_actions)
        true = proprio(env.dof_pos, env.dof_vel, env.base_ang_vel, env.euler, env.actions)
        privileged = {
            "action_diff": env.actions - env.last_actions,
            "base_lin_vel": env.base_lin_vel * o.lin_vel_scale,
            "friction": env.friction[:, None],
            "contact_phase": env.foot_contact.float() * (~reset)[:, None],
            "disturbance_force": env.push_wrench[:, 0:2] * o.force_scale,
            "disturbance_torque": env.push_wrench[:, 3:6] * o.torque_scale,
            "gait_phase": env.stance_mask,
            "body_weight": (env.total_mass / env.cfg.robot.nominal_mass)[:, None],
            "height_map": self.height_scan(env.base_pos, env.euler[:, 2], env.tterrain),
        }
        return sensed, true, privileged

    def compute(self, env: CasbotLocomotionEnv, reset: torch.Tensor) -> tuple[TensorDict, torch.Tensor]:
        """Every group of ``env``'s state this step: :meth:`build` of :meth:`parts`."""
        return self.build(*self.parts(env, reset), reset)

    def _clean(self, x: torch.Tensor) -> torch.Tensor:
        clip = self.cfg.clip
        return torch.nan_to_num(x, nan=0.0, posinf=clip, neginf=-clip).clamp(-clip, clip)

    def build(
        self, sensed: Parts, true: Parts, privileged: Parts, reset: torch.Tensor
    ) -> tuple[TensorDict, torch.Tensor]:
        """Every group of the config from the components of the sensed and the true proprio frame
        and of the privileged frame; ``reset (N,)`` worlds get their stacks refilled.

        Returns the groups and ``(N,)`` bool: the worlds whose frames were not finite before the
        clean-up (the env resets them as faults)."""
        lay = self.layout
        obs_policy = frame(lay.proprio, sensed)
        if self.cfg.noise.enabled:  # sensor noise, in observation units (one draw for the whole frame)
            obs_policy = obs_policy + torch.randn_like(obs_policy) * self.proprio_noise_std
        priv = frame(lay.privileged, privileged)
        state = torch.cat([frame(lay.proprio, true), priv], dim=-1)
        finite = torch.isfinite(obs_policy).all(dim=1) & torch.isfinite(priv).all(dim=1)
        fault = ~(finite & torch.isfinite(state).all(dim=1))
        obs_policy, priv, state = self._clean(obs_policy), self._clean(priv), self._clean(state)
        groups: dict[str, torch.Tensor] = {
            "policy": self.stack_policy.push(obs_policy, reset),
            "privileged": self.stack_priv.push(priv, reset),
            "critic": self.stack_critic.push(state, reset),
        }
        if "aux" in self.groups:
            groups["aux"] = self._clean(frame(lay.aux, {**true, **privileged}))
        if self.stack_disc is not None:
            groups["disc_state"] = self.stack_disc.push(state, reset)
        groups = {k: v for k, v in groups.items() if k in self.groups}
        return TensorDict(groups, batch_size=[self.num_envs], device=self.device), fault
