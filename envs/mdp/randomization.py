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


def _put(field: torch.Tensor, mask: torch.Tensor, value: torch.Tensor) -> None:
    """``field[w] = value[w]`` for the worlds ``w`` in ``mask`` (``(N,)`` bool), in one kernel.

    ``value`` broadcasts against ``field``; ``field`` may be a strided view (one column of a
    model field) and is written in place, so the model field keeps its storage (graph replay).
    """
    m = mask.view(-1, *([1] * (field.dim() - 1)))
    torch.where(m, value, field, out=field)


def _selector(env, name: str, shape: tuple[int, ...], index: tuple) -> torch.Tensor:
    """A cached boolean mask of ``shape`` that is True at ``index`` (which entries a field draws)."""
    cache = env.__dict__.setdefault("_dr_selectors", {})
    if name not in cache:
        sel = torch.zeros(shape, dtype=torch.bool, device=env.device)
        sel[index] = True
        cache[name] = sel
    return cache[name]


def sample(env, mask: torch.Tensor) -> None:
    """Resample every randomized quantity of the worlds in ``mask``.

    Each quantity is drawn for all worlds and written into the worlds in ``mask`` only, entry by
    entry (entries a field does not randomise are never written and keep the MJCF's values).
    """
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
    geoms = env.contact_geom_ids
    mu = u(cfg.friction, nominal=env.cfg.static_friction)
    sel = _selector(env, "geom_friction", tuple(f["geom_friction"].shape[1:]), (geoms, 0))
    _put(f["geom_friction"], mask, torch.where(sel, mu[:, None, None], f["geom_friction"]))
    _put(env.friction, mask, mu)
    zeta = restitution_to_damping_ratio(u(cfg.restitution, nominal=0.0))
    sel = _selector(env, "geom_solref", tuple(f["geom_solref"].shape[1:]), (geoms, 1))
    _put(f["geom_solref"], mask, torch.where(sel, zeta[:, None, None], f["geom_solref"]))

    # --- masses: base additive, links multiplicative (inertia scaled with the mass), COM shift
    base = env.base_body_id
    link_scale = u(cfg.link_mass, shape=(n, f0["body_mass"].shape[1]), nominal=1.0)
    link_scale[:, 0] = 1.0  # world body
    link_scale[:, base] = 1.0
    mass = f0["body_mass"] * link_scale
    inertia = f0["body_inertia"] * link_scale[..., None]
    mass[:, base] = mass[:, base] + u(cfg.base_mass, nominal=0.0)
    _put(f["body_mass"], mask, mass)
    _put(f["body_inertia"], mask, inertia)
    _put(f["body_ipos"][:, base], mask, f0["body_ipos"][:, base] + u(cfg.com_displacement, shape=(n, 3), nominal=0.0))
    _put(env.total_mass, mask, mass.sum(dim=1))

    # --- PD gains and torque limits
    kp_s = u(cfg.stiffness, shape=(n, nu), nominal=1.0)
    kd_s = u(cfg.damping, shape=(n, nu), nominal=1.0)
    tau_s = u(cfg.torque, shape=(n, nu), nominal=1.0)
    _put(f["actuator_gainprm"][..., 0], mask, f0["actuator_gainprm"][..., 0] * kp_s * tau_s)
    _put(f["actuator_biasprm"][..., 1], mask, f0["actuator_biasprm"][..., 1] * kp_s * tau_s)
    _put(f["actuator_biasprm"][..., 2], mask, f0["actuator_biasprm"][..., 2] * kd_s * tau_s)
    _put(f["actuator_forcerange"], mask, f0["actuator_forcerange"] * tau_s[..., None])

    # --- joint friction, damping, armature (leg dofs)
    if on:
        coul = u(cfg.coulomb_friction, shape=(n, nu)) * u(cfg.joint_friction, shape=(n, nu))
        visc = u(cfg.viscous_friction, shape=(n, nu)) * u(cfg.joint_damping, shape=(n, nu))
        arm = u(cfg.joint_armature, shape=(n, nu))
        for key, val in (("dof_frictionloss", coul), ("dof_damping", visc), ("dof_armature", arm)):
            if env.leg_dof_slice is not None:  # a view: one masked write
                _put(f[key][:, env.leg_dof_slice], mask, val)
            else:
                full = f[key].clone()
                full[:, env.leg_dof_ids] = val
                _put(f[key], mask, full)

    # --- motor offsets and lags (env-side buffers)
    _put(env.motor_offset, mask, u(cfg.motor_offset, shape=(n, nu), nominal=0.0))
    _put(env.action_lag, mask, ui(cfg.action_lag))
    _put(env.obs_motor_lag, mask, ui(cfg.obs_motor_lag))
    _put(env.obs_action_lag, mask, ui(cfg.obs_action_lag))
    _put(env.obs_imu_lag, mask, ui(cfg.obs_imu_lag))
