"""Reward terms of the paper's reward table, each ``fn(env, **params) -> Tensor (N,)``.

Terms read the per-step quantities the env computes once (all ``(N, ...)`` tensors):
``base_lin_vel``/``base_ang_vel`` (base frame), ``euler`` (roll, pitch, yaw), ``base_height``
(above the terrain below the base), ``commands`` (vx, vy, yaw rate), ``dof_pos``, ``default_dof_pos``,
``dof_names`` (the J leg joints, action order), ``dof_vel``, ``dof_acc``, ``torques``, ``actions``,
``last_actions``, ``last_last_actions``, ``foot_forces (N,2)``, ``foot_contact (N,2)``,
``stance_mask (N,2)``, ``foot_height (N,2)``, ``swing_target (N,2)``, ``collision_forces (N,K)``,
``terminated (N,)``; on request (``needs``) ``foot_mode_time (N,2)``, ``foot_xy_vel (N,2,2)``.
The weights live in ``envs.config.RewardsCfg``.

``phi(e, w) = exp(-w ||e||^2)`` is the paper's tracking kernel. A term that reads state the env
keeps only on request declares it in a ``needs`` attribute (``{state: param}``: the state and the
parameter that configures it, None when no parameter does), so the env finds it by what it needs,
not by the term's name.
"""

from __future__ import annotations

import functools

import torch


def phi(e: torch.Tensor, w: float) -> torch.Tensor:
    """Paper kernel ``exp(-w * ||e||^2)`` over the last dim; ``w = inf`` gives ``1[e == 0]``."""
    sq = e.square().sum(dim=-1)
    if w == float("inf"):
        return (sq == 0).float()
    return torch.exp(-w * sq)


def base_orientation(env, w: float = 5.0) -> torch.Tensor:
    """phi(P^b_{alpha beta}, w): roll and pitch of the base towards zero."""
    return phi(env.euler[:, :2], w)


def default_joint_pos(env, w: float = 2.0, joints: list[str] | None = None) -> torch.Tensor:
    """phi(theta_t - theta_0, w) over the leg joints (the table's formula).

    ``joints``: only the leg joints whose names contain one of these strings enter the error
    (``env.dof_names`` gives the names), e.g. ``["hip_yaw", "hip_roll"]`` as humanoid-gym's
    default-pose term, which leaves the pitch joints free to swing the legs. ``None``: all of them."""
    e = env.dof_pos - env.default_dof_pos
    if joints is not None:
        e = e * joint_mask(tuple(env.dof_names), tuple(joints), str(e.device))
    return phi(e, w)


@functools.lru_cache(maxsize=32)
def joint_mask(names: tuple[str, ...], joints: tuple[str, ...], device: str) -> torch.Tensor:
    """``(J,)`` 1.0 where ``names[j]`` contains one of ``joints``, else 0.0 (cached per device)."""
    unknown = [k for k in joints if not any(k in n for n in names)]
    if unknown:
        raise ValueError(f"reward term joints {unknown} match no joint; the joints are {list(names)}")
    return torch.tensor([float(any(k in n for k in joints)) for n in names], device=device)


def base_height(env, target: float | None = None, w: float = 100.0) -> torch.Tensor:
    """phi(P^b_z - target, w) with the base height measured above the terrain below it;
    ``target`` None: the robot's ``base_height_target``."""
    if target is None:
        target = env.cfg.robot.base_height_target
    return phi((env.base_height - target).unsqueeze(-1), w)


def velocity_mismatch(env, w: float = 5.0) -> torch.Tensor:
    """phi of the uncommanded base velocities (v_z, roll rate, pitch rate), all commanded zero."""
    e = torch.stack([env.base_lin_vel[:, 2], env.base_ang_vel[:, 0], env.base_ang_vel[:, 1]], dim=-1)
    return phi(e, w)


def tracking_lin_vel(env, w: float = 5.0, planar: bool = False) -> torch.Tensor:
    """phi(v^b_xyz - CMD_xyz, w) with CMD_z = 0 (the table's formula).

    ``planar=True``: phi over (v_x, v_y) only, as humanoid-gym's tracking term (v_z then enters
    only through ``velocity_mismatch``)."""
    if planar:
        return phi(env.base_lin_vel[:, :2] - env.commands[:, :2], w)
    cmd = torch.cat([env.commands[:, :2], torch.zeros_like(env.commands[:, :1])], dim=-1)
    return phi(env.base_lin_vel - cmd, w)


def tracking_ang_vel(env, w: float = 5.0, yaw_only: bool = False, filter_s: float = 0.0) -> torch.Tensor:
    """phi(omega^b - CMD_{alpha beta gamma}, w) with CMD roll/pitch rates = 0 (the table's formula).

    ``yaw_only=True``: phi of the yaw-rate error only, as humanoid-gym's tracking term (roll and
    pitch rates then enter only through ``velocity_mismatch``). With the table's formula the
    roll/pitch wobble of a stepping robot scales the whole term down, yaw signal included.

    ``filter_s > 0`` (outside the paper's table; the default recipe's 0.25 s): the yaw rate in the error
    is ``env.yaw_rate_filtered`` ``(N,)``, the env's exponential moving average of the body yaw rate
    with that time constant [s] (roll and pitch rates stay raw). A heading that wobbles by a yaw-rate
    RMS sigma scales the kernel by about 1 / sqrt(1 + 2 w sigma^2) whatever the mean yaw rate, so
    turning as commanded earns almost nothing (``docs/scripts/command_response.py`` prints the kernel
    as played and with the mean yaw rate on the command); the filter removes the fast part of that
    wobble from the error."""
    wz = env.yaw_rate_filtered if filter_s > 0 else env.base_ang_vel[:, 2]
    if yaw_only:
        return phi((wz - env.commands[:, 2]).unsqueeze(-1), w)
    err = torch.cat([env.base_ang_vel[:, :2], (wz - env.commands[:, 2]).unsqueeze(-1)], dim=-1)
    return phi(err, w)


tracking_ang_vel.needs = {"yaw_rate_filtered": "filter_s"}
"""What the term reads beyond the per-step state: the env's filtered yaw rate, whose time constant
is the term's ``filter_s`` parameter (``envs.mdp.reward_manager.RewardManager.yaw_filter_s``)."""


def contact_forces(env, threshold: float = 400.0, max_excess: float = 100.0) -> torch.Tensor:
    """sum over feet of clip(F - threshold, 0, max_excess) [N] (penalised: negative weight)."""
    return (env.foot_forces - threshold).clamp(0.0, max_excess).sum(dim=-1)


def contact_pattern(env, w: float = float("inf")) -> torch.Tensor:
    """phi(I_p(t) - I_d(t), w): with w = inf, 1 when both feet match the gait's contact mask."""
    return phi(env.stance_mask - env.foot_contact.float(), w)


def feet_clearance(env, w: float = 500.0) -> torch.Tensor:
    """r_fc over swing feet: sum_swing phi(h_feet - h_target, w).

    The table writes ``sum_swing |h_feet - h_target|`` with a positive weight (1.6); rewarding the
    error would push feet away from the reference, so the error enters through the paper's own
    kernel phi and the reward grows as the swing foot tracks the quintic reference.
    """
    swing = 1.0 - env.stance_mask
    err = (env.foot_height - env.swing_target).unsqueeze(-1)
    return (swing * phi(err, w)).sum(dim=-1)


def feet_air_time(env, threshold: float = 0.4, min_command: float = 0.1) -> torch.Tensor:
    """Isaac Lab's biped air-time term [s]: in single support, the shorter of the two feet's times in
    their current contact mode (the stance foot's time on the ground, the swing foot's time in the
    air), capped at ``threshold``; 0 in double support and flight, and 0 where the planar command's
    norm is <= ``min_command``, so standing still earns nothing for stepping. It pays for long,
    alternating steps without a clock. ``env.foot_mode_time (N,2)`` is the time [s] each foot has
    held its contact state (``envs.mdp.gait.update_mode_time``)."""
    single = env.foot_contact.sum(dim=-1) == 1
    r = torch.where(single, env.foot_mode_time.min(dim=-1).values, 0.0).clamp(max=threshold)
    moving = torch.linalg.vector_norm(env.commands[:, :2], dim=-1) > min_command
    return r * moving.float()


feet_air_time.needs = {"foot_mode_time": None}
"""What the term reads beyond the per-step state: the time each foot has held its contact state,
which the env keeps only when an active term needs it (``RewardManager.needs``)."""


def feet_slide(env) -> torch.Tensor:
    """After Isaac Lab's foot-slide term [m/s]: the sum over the feet in contact of their planar
    speed (penalised: negative weight), so shuffling forward on sliding feet costs what it moves.
    Isaac Lab reads the instantaneous body velocity and a contact seen in any of the last physics
    steps; here ``env.foot_xy_vel (N,2,2)`` is each foot site's mean planar velocity over the last
    control step (``envs.mdp.gait.update_foot_velocity``) and the contact is the step's end
    (``foot_contact``), so a touch-down step also counts the end of its swing."""
    speed = torch.linalg.vector_norm(env.foot_xy_vel, dim=-1)  # (N, 2)
    return (speed * env.foot_contact.float()).sum(dim=-1)


feet_slide.needs = {"foot_xy_vel": None}
"""The feet's planar velocity, which the env keeps only when an active term needs it."""


def collision(env, threshold: float = 0.1) -> torch.Tensor:
    """n_collision = sum_i 1(F_i > threshold) over non-foot collision bodies (penalised)."""
    return (env.collision_forces > threshold).float().sum(dim=-1)


def action_smoothness(env, first: float = 0.0, magnitude: float = 0.0) -> torch.Tensor:
    """||a_t - 2 a_{t-1} + a_{t-2}||_2 (penalised), the paper's second difference (its table's norm).

    ``first`` adds ``first x ||a_t - a_{t-1}||^2`` and ``magnitude`` adds ``magnitude x sum |a_t|``:
    the source codebases' smoothness term (humanoid-gym, EngineAI) adds both (first = 1, magnitude
    = 0.05) to the second difference, which they square.
    """
    r = torch.linalg.vector_norm(env.actions - 2.0 * env.last_actions + env.last_last_actions, dim=-1)
    if first:
        r = r + first * (env.actions - env.last_actions).square().sum(dim=-1)
    if magnitude:
        r = r + magnitude * env.actions.abs().sum(dim=-1)
    return r


def track_vel_hard(env, w: float = 10.0, linear: float = 0.2) -> torch.Tensor:
    """humanoid-gym's sharp tracking term: the mean of ``exp(-w |e_xy|)`` and ``exp(-w |e_yaw|)``,
    minus ``linear x (|e_xy| + |e_yaw|)``: it keeps paying for every cm/s closer to the command,
    where the paper's Gaussian kernel is already flat."""
    e_xy = torch.linalg.vector_norm(env.commands[:, :2] - env.base_lin_vel[:, :2], dim=-1)
    e_yaw = (env.commands[:, 2] - env.base_ang_vel[:, 2]).abs()
    return 0.5 * (torch.exp(-w * e_xy) + torch.exp(-w * e_yaw)) - linear * (e_xy + e_yaw)


def low_speed(env, low: float = 0.5, high: float = 1.2, min_command: float = 0.1) -> torch.Tensor:
    """humanoid-gym's forward-speed band: -1 below ``low`` x the commanded |vx|, 0 above ``high`` x,
    +1.2 inside the band, -2 for moving against the command; 0 where |vx command| <= ``min_command``."""
    v, c = env.base_lin_vel[:, 0], env.commands[:, 0]
    r = torch.where(v.abs() < low * c.abs(), -1.0, torch.where(v.abs() > high * c.abs(), 0.0, 1.2))
    r = torch.where(torch.sign(v) != torch.sign(c), -2.0, r)
    return r * (c.abs() > min_command).float()


def joint_acceleration(env) -> torch.Tensor:
    """||theta_ddot||^2 (penalised)."""
    return env.dof_acc.square().sum(dim=-1)


def joint_torque(env) -> torch.Tensor:
    """||tau||^2 (penalised)."""
    return env.torques.square().sum(dim=-1)


def joint_power(env) -> torch.Tensor:
    """sum_i |tau_i * theta_dot_i| [W] (penalised)."""
    return (env.torques * env.dof_vel).abs().sum(dim=-1)


def termination(env) -> torch.Tensor:
    """1 on the step a world terminates (fall or base contact; not a time-out or a physics fault),
    else 0 (penalised; not in the paper's table). ``env.terminated (N,)`` bool is this step's
    termination flag. Configure it with ``after_clip=True`` so that ``only_positive`` cannot clip it away."""
    return env.terminated.float()
