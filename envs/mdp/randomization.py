"""Domain randomization (paper table), per world, written into mujoco_warp's batched model fields.

``sample(env, mask)`` draws new values for the worlds in ``mask (N,)`` and writes them with
``torch.where`` (no host sync, no per-env loop). With randomization disabled every world keeps the
MJCF's nominal values (mu = ``static_friction``, no lags, no offsets).
"""

from __future__ import annotations

import math

import torch


def uniform(lo: float, hi: float, shape: tuple[int, ...], device, generator=None) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(shape, device=device, generator=generator)


def restitution_to_damping_ratio(e: torch.Tensor) -> torch.Tensor:
    """Damping ratio of a spring-damper contact with coefficient of restitution ``e`` (e=0 -> 1)."""
    e = e.clamp(1e-6, 1.0)
    ln = torch.log(e)
    zeta = -ln / torch.sqrt(math.pi**2 + ln * ln)
    return torch.where(e <= 1e-6, torch.ones_like(zeta), zeta).clamp(max=1.0)


def _where(mask: torch.Tensor, new: torch.Tensor, old: torch.Tensor) -> torch.Tensor:
    m = mask.view(-1, *([1] * (old.dim() - 1)))
    return torch.where(m, new, old)


def sample(env, mask: torch.Tensor) -> None:
    """Resample every randomized quantity of the worlds in ``mask``."""
    cfg = env.cfg.randomization
    n, dev = env.num_envs, env.device
    f = env.sim.model_fields
    f0 = env.sim.default_model_fields
    nu = env.num_actions
    on = cfg.enabled

    def u(rng: tuple[float, float], shape=(n,), nominal: float | None = None) -> torch.Tensor:
        if not on:
            return torch.full(shape, nominal if nominal is not None else 0.5 * (rng[0] + rng[1]), device=dev)
        return uniform(rng[0], rng[1], shape, dev)

    def ui(rng: tuple[int, int]) -> torch.Tensor:
        if not on:
            return torch.zeros(n, dtype=torch.long, device=dev)
        return torch.randint(rng[0], rng[1] + 1, (n,), device=dev)

    # --- contact: friction and restitution on the robot's collision geoms and the terrain
    mu = u(cfg.friction, nominal=env.cfg.static_friction)
    geoms = env.contact_geom_ids
    fr = f0["geom_friction"].clone()
    fr[:, geoms, 0] = mu[:, None]
    f["geom_friction"].copy_(_where(mask, fr, f["geom_friction"]))
    env.friction.copy_(_where(mask, mu, env.friction))
    zeta = restitution_to_damping_ratio(u(cfg.restitution, nominal=0.0))
    sr = f0["geom_solref"].clone()
    sr[:, geoms, 1] = zeta[:, None]
    f["geom_solref"].copy_(_where(mask, sr, f["geom_solref"]))

    # --- masses: base additive, links multiplicative (inertia scaled with the mass), COM shift
    base = env.base_body_id
    mass = f0["body_mass"].clone()
    inertia = f0["body_inertia"].clone()
    link_scale = u(cfg.link_mass, shape=(n, mass.shape[1]), nominal=1.0)
    link_scale[:, 0] = 1.0  # world body
    link_scale[:, base] = 1.0
    mass = mass * link_scale
    inertia = inertia * link_scale[..., None]
    mass[:, base] = mass[:, base] + u(cfg.base_mass, nominal=0.0)
    f["body_mass"].copy_(_where(mask, mass, f["body_mass"]))
    f["body_inertia"].copy_(_where(mask, inertia, f["body_inertia"]))
    ipos = f0["body_ipos"].clone()
    ipos[:, base] = ipos[:, base] + u(cfg.com_displacement, shape=(n, 3), nominal=0.0)
    f["body_ipos"].copy_(_where(mask, ipos, f["body_ipos"]))
    env.total_mass.copy_(_where(mask, mass.sum(dim=1), env.total_mass))

    # --- PD gains and torque limits
    kp_s = u(cfg.stiffness, shape=(n, nu), nominal=1.0)
    kd_s = u(cfg.damping, shape=(n, nu), nominal=1.0)
    tau_s = u(cfg.torque, shape=(n, nu), nominal=1.0)
    gain = f0["actuator_gainprm"].clone()
    bias = f0["actuator_biasprm"].clone()
    gain[..., 0] = gain[..., 0] * kp_s * tau_s
    bias[..., 1] = bias[..., 1] * kp_s * tau_s
    bias[..., 2] = bias[..., 2] * kd_s * tau_s
    frange = f0["actuator_forcerange"] * tau_s[..., None]
    f["actuator_gainprm"].copy_(_where(mask, gain, f["actuator_gainprm"]))
    f["actuator_biasprm"].copy_(_where(mask, bias, f["actuator_biasprm"]))
    f["actuator_forcerange"].copy_(_where(mask, frange, f["actuator_forcerange"]))

    # --- joint friction, damping, armature (leg dofs)
    dofs = env.leg_dof_ids
    if on:
        coul = u(cfg.coulomb_friction, shape=(n, nu)) * u(cfg.joint_friction, shape=(n, nu))
        visc = u(cfg.viscous_friction, shape=(n, nu)) * u(cfg.joint_damping, shape=(n, nu))
        arm = u(cfg.joint_armature, shape=(n, nu))
        fl = f0["dof_frictionloss"].clone()
        dm = f0["dof_damping"].clone()
        am = f0["dof_armature"].clone()
        fl[:, dofs] = coul
        dm[:, dofs] = visc
        am[:, dofs] = arm
        f["dof_frictionloss"].copy_(_where(mask, fl, f["dof_frictionloss"]))
        f["dof_damping"].copy_(_where(mask, dm, f["dof_damping"]))
        f["dof_armature"].copy_(_where(mask, am, f["dof_armature"]))

    # --- motor offsets and lags (env-side buffers)
    env.motor_offset.copy_(_where(mask, u(cfg.motor_offset, shape=(n, nu), nominal=0.0), env.motor_offset))
    env.action_lag.copy_(_where(mask, ui(cfg.action_lag), env.action_lag))
    env.obs_motor_lag.copy_(_where(mask, ui(cfg.obs_motor_lag), env.obs_motor_lag))
    env.obs_action_lag.copy_(_where(mask, ui(cfg.obs_action_lag), env.obs_action_lag))
    env.obs_imu_lag.copy_(_where(mask, ui(cfg.obs_imu_lag), env.obs_imu_lag))
