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


def restitution_solref(
    e: torch.Tensor, timeconst: torch.Tensor, keep_stiffness: bool = True
) -> tuple[torch.Tensor, torch.Tensor]:
    """MuJoCo ``solref = (timeconst, dampratio)`` of a contact with coefficient of restitution ``e``.

    The damping ratio is ``restitution_to_damping_ratio(e)``. MuJoCo's reference spring has
    stiffness ``k ~ 1 / (timeconst * dampratio)^2`` and damping ``b ~ 2 / timeconst``, so lowering
    the damping ratio at a fixed ``timeconst`` also makes the contact stiffer: at e = 0.4 (ratio
    0.28) by 13x, with a time scale ``timeconst * dampratio`` of 5.6 ms, about one 5 ms physics
    step, where a 1 m/s impact bounces back at 0.71 (``docs/scripts/restitution_bounce.py``). With
    ``keep_stiffness`` the time constant becomes ``timeconst / dampratio``: the spring keeps the
    nominal contact's stiffness, only its damping drops, and its time scale never falls below the
    nominal ``timeconst``. ``e`` and ``timeconst`` broadcast; returns ``(timeconst, dampratio)`` of
    their broadcast shape.
    """
    zeta = restitution_to_damping_ratio(e)
    tc, zeta = torch.broadcast_tensors(timeconst / zeta if keep_stiffness else timeconst, zeta)
    return tc, zeta


LAG_ROWS = ("action_lag", "obs_motor_lag", "obs_action_lag", "obs_imu_lag")
"""The four lag rows: ``RandomizationCfg`` range fields and the per-world lag tensors of
``envs.mdp.lags.Lags`` alike."""


def lag_physics_steps(k, step_s: float, dt: float):
    """Lag of ``k`` table steps (int or integer tensor) of ``step_s`` seconds in physics steps of
    ``dt``: ``round(k x step_s / dt)`` (halves round up), same type as ``k``."""
    ratio = step_s / dt
    if isinstance(k, torch.Tensor):
        return torch.floor(k.float() * ratio + 0.5).to(k.dtype)
    return int(math.floor(k * ratio + 0.5))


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


def _uniform_block(env, on: bool, spec: list[tuple[str, tuple[float, float], int, float | None]]) -> dict:
    """Draw ``U(lo, hi)`` for every ``(name, (lo, hi), width, nominal)`` of ``spec`` at once (rand + addcmul).

    Returns ``{name: (N, width)}`` views of one ``(N, sum of widths)`` draw. With ``on`` False each
    entry is its ``nominal`` value (``None``: the range's midpoint). The bounds are cached on the env.
    """
    key = ("_dr_uniform", on)
    cache = env.__dict__.setdefault("_dr_blocks", {})
    if key not in cache:
        lo, hi, cols, at = [], [], {}, 0
        for name, (a, b), width, nominal in spec:
            if not on:
                a = b = 0.5 * (a + b) if nominal is None else nominal
            lo += [a] * width
            hi += [b] * width
            cols[name] = (at, at + width)
            at += width
        lo_t = torch.tensor(lo, dtype=torch.float32, device=env.device)
        cache[key] = (lo_t, torch.tensor(hi, dtype=torch.float32, device=env.device) - lo_t, cols)
    lo_t, span, cols = cache[key]
    if on:
        r = torch.addcmul(lo_t, span, torch.rand(env.num_envs, lo_t.shape[0], device=env.device))
    else:
        r = lo_t.expand(env.num_envs, -1)
    return {name: r[:, a:b] for name, (a, b) in cols.items()}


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

    # every uniform quantity of the table in one draw (one kernel instead of three per quantity);
    # with randomization off each takes its nominal value
    nb = f0["body_mass"].shape[1]
    d = _uniform_block(
        env,
        on,
        [
            ("mu", cfg.friction, 1, env.cfg.static_friction),
            ("restitution", cfg.restitution, 1, 0.0),
            ("link_mass", cfg.link_mass, nb, 1.0),
            ("base_mass", cfg.base_mass, 1, 0.0),
            ("com", cfg.com_displacement, 3, 0.0),
            ("kp", cfg.stiffness, nu, 1.0),
            ("kd", cfg.damping, nu, 1.0),
            ("tau", cfg.torque, nu, 1.0),
            ("coulomb", cfg.coulomb_friction, nu, None),
            ("joint_friction", cfg.joint_friction, nu, None),
            ("viscous", cfg.viscous_friction, nu, None),
            ("joint_damping", cfg.joint_damping, nu, None),
            ("armature", cfg.joint_armature, nu, None),
            ("motor_offset", cfg.motor_offset, nu, 0.0),
        ],
    )

    def ui(rng: tuple[int, int]) -> torch.Tensor:
        if not on:
            return torch.zeros(n, dtype=torch.long, device=dev)
        return torch.randint(rng[0], rng[1] + 1, (n,), device=dev)

    # --- contact: friction and restitution on the robot's collision geoms and the terrain
    geoms = env.contact_geom_ids
    mu = d["mu"][:, 0]
    sel = _selector(env, "geom_friction", tuple(f["geom_friction"].shape[1:]), (geoms, 0))
    _put(f["geom_friction"], mask, torch.where(sel, mu[:, None, None], f["geom_friction"]))
    _put(env.friction, mask, mu)
    tc0 = f0["geom_solref"][:, :, :1]  # (N or 1, ngeom, 1): the MJCF's contact time constants
    tc, zeta = restitution_solref(d["restitution"][:, :, None], tc0, cfg.restitution_keeps_stiffness)
    sel = _selector(env, "geom_solref", tuple(f["geom_solref"].shape[1:]), (geoms,))
    _put(f["geom_solref"], mask, torch.where(sel, torch.cat([tc, zeta], dim=-1), f["geom_solref"]))

    # --- masses: base additive, links multiplicative (inertia scaled with the mass), COM shift
    base = env.base_body_id
    fixed = _selector(env, "unscaled_links", (nb,), ([0, base],))  # the world body and the base
    link_scale = torch.where(fixed, 1.0, d["link_mass"])
    mass = f0["body_mass"] * link_scale
    inertia = f0["body_inertia"] * link_scale[..., None]
    mass = mass + d["base_mass"] * _selector(env, "base_body", (nb,), (base,))
    _put(f["body_mass"], mask, mass)
    _put(f["body_inertia"], mask, inertia)
    _put(f["body_ipos"][:, base], mask, f0["body_ipos"][:, base] + d["com"])
    _put(env.total_mass, mask, mass.sum(dim=1))

    # --- PD gains and torque limits
    kp_s, kd_s, tau_s = d["kp"], d["kd"], d["tau"]
    _put(f["actuator_gainprm"][..., 0], mask, f0["actuator_gainprm"][..., 0] * kp_s * tau_s)
    _put(f["actuator_biasprm"][..., 1], mask, f0["actuator_biasprm"][..., 1] * kp_s * tau_s)
    _put(f["actuator_biasprm"][..., 2], mask, f0["actuator_biasprm"][..., 2] * kd_s * tau_s)
    _put(f["actuator_forcerange"], mask, f0["actuator_forcerange"] * tau_s[..., None])

    # --- joint friction, damping, armature (leg dofs)
    if on:
        coul = d["coulomb"] * d["joint_friction"]
        visc = d["viscous"] * d["joint_damping"]
        arm = d["armature"]
        for key, val in (("dof_frictionloss", coul), ("dof_damping", visc), ("dof_armature", arm)):
            if env.leg_dof_slice is not None:  # a view: one masked write
                _put(f[key][:, env.leg_dof_slice], mask, val)
            else:
                full = f[key].clone()
                full[:, env.leg_dof_ids] = val
                _put(f[key], mask, full)

    # --- motor offsets (the env's) and lags (``env.lags``: ``envs.mdp.lags.Lags``)
    _put(env.motor_offset, mask, d["motor_offset"])
    dt = env.cfg.sim.dt
    for k in LAG_ROWS:
        _put(getattr(env.lags, k), mask, lag_physics_steps(ui(getattr(cfg, k)), cfg.lag_step_s, dt))
