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
    ``exp(-4 e^2)`` and a yaw-only ``exp(-2 e^2)`` on the yaw rate's moving average, time constant
    0.25 s, both at weight 2.0), no zero clip of the summed reward but a fall penalty (Isaac Lab,
    mjlab), no gait-shaping terms (base height, velocity mismatch, contact pattern, foot clearance,
    the source codebases' speed terms), a lighter default-pose term (0.3). Of the commands, a tenth
    stand and a fifth walk straight ahead (mjlab's shares), and the command curriculum widens the
    forward range alone (legged_gym's rule) until it reaches 1.5 m/s, then the backward, lateral
    and yaw ranges up to the paper's (which its evaluation also commands: vx and vy up to 1.5 m/s).
    Level 0 of the terrain curriculum is flat: step and obstacle heights and the rough slopes'
    noise grow from 0 at level 0 to the paper's 24.95 / 24 / 5 cm at the top (the paper: 5 cm
    steps, obstacles and noise from level 0 on), and only robots that fell are demoted
    (unitree_rl_lab PR #60).

    Each rung won a measured A/B, one seed per arm on one GPU: the rewards, the command shares and
    the forward-axis curriculum on flat ground (``docs/results.md``, "The default recipe"); the
    flat level 0, the yaw term's kernel and weight, its filtered yaw rate and the fall-only
    demotion on the full curriculum (``docs/ab_outcomes.md``: "A flat level 0", "Turning",
    "Heading commands, the commanded promotion and the yaw weight", "The filtered yaw rate and the
    fall-only demotion": terrain level 4.3 against 1.4 at ~1100 iterations). The table itself stays
    the dataclass defaults (``envs.config``, ``casbot_se_env_cfg``), trained by the task
    ``casbot_teacher_paper``. The recipe's PPO update is the agent side's:
    ``cfg.agents.walking_update``."""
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
    # the gait's yaw wobble taxes walking under the raw yaw rate; its 0.25 s moving average keeps the turn
    r.tracking_ang_vel.params.update(w=2.0, yaw_only=True, filter_s=0.25)
    r.only_positive = False
    r.termination.weight = -200.0
    c = cfg.commands
    c.standing_share, c.forward_share = 0.1, 0.2
    c.curriculum_axes = "forward_first"  # the forward range first (legged_gym), then the paper's other ranges
    t = cfg.terrain  # a flat level 0: steps, obstacles and rough noise grow from 0 to the paper's top
    t.stair_height = (0.0, t.stair_height[1])
    t.obstacle_height = (0.0, t.obstacle_height[1])
    t.rough_noise = (0.0, t.rough_noise[1])
    t.demotion = "fell"  # time-outs keep their level: the terrain, not the tracking, sets where a robot trains
    return cfg
