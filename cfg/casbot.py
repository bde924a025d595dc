"""The CASBOT SE tasks' env config: the env config of ``envs.config`` on the CASBOT SE, and the
default recipe every task applies to it.

- ``casbot_se_env_cfg()``: the paper's tables (the ``envs.config`` defaults) with the CASBOT SE
  (``envs.robots.casbot_se``) as the robot.
- ``commanded_walking(cfg)``: the default recipe (rewards, commands, terrain) that the tasks apply on top.

The config dataclasses (``EnvCfg``, ``RewardsCfg``, ...) are ``envs.config``'s, importable from
here as well.
"""

from __future__ import annotations

from envs.config import (
    CommandsCfg,
    ControlCfg,
    EnvCfg,
    GaitCfg,
    NoiseCfg,
    ObservationsCfg,
    RandomizationCfg,
    RewardsCfg,
    RewardTerm,
    TerminationCfg,
)
from envs.robots.casbot_se import casbot_se_cfg

__all__ = [
    "CommandsCfg",
    "ControlCfg",
    "EnvCfg",
    "GaitCfg",
    "NoiseCfg",
    "ObservationsCfg",
    "RandomizationCfg",
    "RewardTerm",
    "RewardsCfg",
    "TerminationCfg",
    "casbot_se_env_cfg",
    "commanded_walking",
]


def casbot_se_env_cfg() -> EnvCfg:
    """The CASBOT SE under the paper's tables: the ``EnvCfg`` defaults, the CASBOT SE as the robot."""
    return EnvCfg(robot=casbot_se_cfg())


def commanded_walking(cfg: EnvCfg) -> EnvCfg:
    """The default recipe of every task (edits ``cfg`` in place and returns it): the reward table
    trimmed to what learns commanded walking fast. Tracking dominates (a planar kernel
    ``exp(-4 e^2)`` and a yaw-only ``exp(-2 e^2)``, both at weight 2.0), no zero clip of the summed
    reward but a fall penalty (Isaac Lab, mjlab), no gait-shaping terms (base height, velocity
    mismatch, contact pattern, foot clearance, the source codebases' speed terms), a lighter
    default-pose term (0.3). Of the commands, a tenth stand and a fifth walk straight ahead
    (mjlab's shares), and the command curriculum widens the forward range alone (legged_gym's
    rule) until it reaches 1.5 m/s, then the backward, lateral and yaw ranges up to the paper's
    (which its evaluation also commands: vx and vy up to 1.5 m/s; no run has reached that phase yet).
    Level 0 of the terrain curriculum is flat: step and obstacle heights and the rough
    slopes' noise grow from 0 at level 0 to the paper's 24.95 / 24 / 5 cm at the top (the paper:
    5 cm steps, obstacles and noise from level 0 on).

    Measured on one H100, flat-ground teachers side by side, 2048 envs each (``docs/results.md``,
    "The default recipe"): these rewards against the table's, speed / command in training 0.66
    against 0.24 at ~2200 iterations; with the command shares and the forward-axis curriculum
    against the same rewards without them, at ~1400 iterations: forward range 1.1 against 0.5 m/s,
    held 1.0 m/s followed at 0.85 against 0.62. On the full curriculum (one H200, 2048 envs each,
    ``docs/ab_outcomes.md``, "A flat level 0"): a flat level 0 without rough noise against the
    paper's terrain, at 1000 iterations, the mean action's speed / command 0.65 against 0.34,
    forward range 1.1 against 0.5 m/s, terrain level 2.4 against 0.06. The yaw term as mjlab weighs
    it against ``exp(-4 e^2)`` at 1.0 (one H100, 2048 envs each, ``docs/ab_outcomes.md``, "Turning"), at
    ~1100 iterations: a held 0.5 rad/s turn in place followed at 0.50 / 0.48 (left / right) against
    0.24 / 0.02, walking at 0.5 m/s and turning at 0.93 / 0.98 against 0.64 / 0.33; its forward
    speed and the terrain lag (0.56 against 0.64 of the command at 1000 iterations, level 1.4
    against 2.9, more falls under the paper's evaluation). The table itself stays the
    dataclass defaults (``envs.config``, ``casbot_se_env_cfg``), trained by the task ``casbot_teacher_paper``. The
    recipe's PPO update is the agent side's: ``cfg.agents.walking_update``."""
    r = cfg.rewards
    for name in (
        "base_height",
        "velocity_mismatch",
        "contact_pattern",
        "feet_clearance",
        "track_vel_hard",
        "low_speed",
    ):
        getattr(r, name).weight = 0.0
    r.default_joint_pos.weight = 0.3
    r.tracking_lin_vel.weight = 2.0
    r.tracking_lin_vel.params.update(w=4.0, planar=True)
    r.tracking_ang_vel.weight = 2.0  # mjlab's yaw tracking: exp(-e^2 / 0.5) at the planar term's weight
    r.tracking_ang_vel.params.update(w=2.0, yaw_only=True)
    r.only_positive = False
    r.termination.weight = -200.0
    c = cfg.commands
    c.standing_share, c.forward_share = 0.1, 0.2
    c.curriculum_axes = "forward_first"  # the forward range first (legged_gym), then the paper's other ranges
    t = cfg.terrain  # a flat level 0: steps, obstacles and rough noise grow from 0 to the paper's top
    t.stair_height = (0.0, t.stair_height[1])
    t.obstacle_height = (0.0, t.obstacle_height[1])
    t.rough_noise = (0.0, t.rough_noise[1])
    return cfg
