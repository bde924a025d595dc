"""Range checks of an env config, run before anything is built from it.

``check_env_cfg(cfg)`` raises one ``ValueError`` naming the first field outside its valid range
(``train.py``, ``play.py`` and ``evaluate.py`` print it as one ``error:`` line). Each owner module
checks its own section (``envs.mdp.commands``, ``envs.mdp.curriculum``); the rest is here.
"""

from __future__ import annotations

import math

from envs.config import EnvCfg
from envs.mdp.commands import check_commands_cfg
from envs.mdp.curriculum import check_terrain_curriculum_cfg

# randomization rows given as (low, high), low <= high; True: the row's values must be >= 0 too
_RANGES: dict[str, bool] = {
    "friction": True,
    "restitution": True,
    "push_vel_xy": False,
    "push_ang_vel": False,
    "base_mass": False,
    "com_displacement": False,
    "stiffness": True,
    "damping": True,
    "torque": True,
    "link_mass": True,
    "motor_offset": False,
    "joint_friction": True,
    "joint_damping": True,
    "joint_armature": True,
    "action_lag": True,
    "obs_motor_lag": True,
    "obs_action_lag": True,
    "obs_imu_lag": True,
    "coulomb_friction": True,
    "viscous_friction": True,
}


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be > 0, got {value!r}")


def check_env_cfg(cfg: EnvCfg) -> None:
    """One ``ValueError`` for the first value of ``cfg`` outside its valid range."""
    if cfg.num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {cfg.num_envs}")
    _positive("episode_length_s", cfg.episode_length_s)
    if not cfg.spawn_xy_range >= 0:
        raise ValueError(f"spawn_xy_range must be >= 0 [m], got {cfg.spawn_xy_range}")
    check_commands_cfg(cfg.commands)
    cc = cfg.commands
    if cc.curriculum:
        terms = cfg.rewards.terms()
        if cc.curriculum_term not in terms:
            raise ValueError(
                f"commands.curriculum_term {cc.curriculum_term!r} is no reward term; the terms are {sorted(terms)}"
            )
        if not terms[cc.curriculum_term].weight > 0:
            raise ValueError(
                f"commands.curriculum_term {cc.curriculum_term!r} has weight {terms[cc.curriculum_term].weight}: "
                "the command curriculum needs a term with a positive weight (or commands.curriculum=false)"
            )
    check_terrain_curriculum_cfg(cfg.terrain)
    _positive("terrain.block_size", cfg.terrain.block_size)
    _positive("terrain.horizontal_scale", cfg.terrain.horizontal_scale)
    r = cfg.randomization
    for name, non_negative in _RANGES.items():
        lo, hi = getattr(r, name)
        if not lo <= hi:
            raise ValueError(f"randomization.{name} must be (low, high) with low <= high, got {(lo, hi)}")
        if non_negative and not lo >= 0:
            raise ValueError(f"randomization.{name} must be >= 0, got {(lo, hi)}")
    if r.restitution[1] >= 1.0:
        raise ValueError(f"randomization.restitution must stay below 1, got {r.restitution}")
    _positive("randomization.lag_step_s [s per table step]", r.lag_step_s)
    _positive("randomization.push_interval_s", r.push_interval_s)
    _positive("randomization.push_duration_s", r.push_duration_s)
    c = cfg.control
    _positive("control.action_scale", c.action_scale)
    _positive("control.natural_freq_hz", c.natural_freq_hz)
    _positive("control.damping_ratio", c.damping_ratio)
    _positive("control.clip_actions", c.clip_actions)
    if not c.contact_threshold >= 0:
        raise ValueError(f"control.contact_threshold must be >= 0 [N], got {c.contact_threshold}")
    t = cfg.termination
    _positive("termination.max_tilt", t.max_tilt)
    _positive("termination.max_joint_vel", t.max_joint_vel)
    if not (t.min_base_height >= 0 and t.base_contact_force >= 0):
        raise ValueError(
            "termination.min_base_height and base_contact_force must be >= 0, "
            f"got {t.min_base_height}, {t.base_contact_force}"
        )
    g = cfg.gait
    _positive("gait.cycle_time", g.cycle_time)
    if not 0.0 <= g.ds_fraction < 1.0:
        raise ValueError(f"gait.ds_fraction must be in [0, 1), got {g.ds_fraction}")
    if not g.still_command >= 0:
        raise ValueError(f"gait.still_command must be >= 0 [m/s, rad/s], got {g.still_command}")
    o = cfg.observations
    for name in ("proprio_frames", "privileged_frames", "critic_frames", "disc_frames"):
        if getattr(o, name) < 1:
            raise ValueError(f"observations.{name} must be >= 1, got {getattr(o, name)}")
    for name in ("level", "dof_pos", "dof_vel", "ang_vel", "euler"):
        if not getattr(o.noise, name) >= 0:
            raise ValueError(f"observations.noise.{name} must be >= 0, got {getattr(o.noise, name)}")
    for name in ("lin_vel_scale", "ang_vel_scale", "dof_pos_scale", "dof_vel_scale", "force_scale", "torque_scale"):
        if not math.isfinite(getattr(o, name)):
            raise ValueError(f"observations.{name} must be a finite number, got {getattr(o, name)}")
    _positive("observations.clip", o.clip)
    if not cfg.static_friction >= 0:
        raise ValueError(f"static_friction must be >= 0, got {cfg.static_friction}")
    if not 0 <= cc.curriculum_threshold:
        raise ValueError(f"commands.curriculum_threshold must be >= 0, got {cc.curriculum_threshold}")
