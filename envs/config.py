"""The locomotion env's config: each paper table reads 1:1 from one dataclass here.

- ``ObservationsCfg``  <- "Summary of Observation Space" + frame counts of the environment table
- ``RewardsCfg``       <- "Overview of Reward Function Composition"
- ``RandomizationCfg`` <- "Overview of Domain Randomization"
- ``TerrainCfg`` (envs/terrain.py) and ``EnvCfg`` <- "Algorithm Environment Parameters"
The algorithm table lives in ``cfg/agents.py``.

Where the paper is vague the choice is written next to the value. The robot is no default: a task
gives ``EnvCfg.robot`` (``envs.robots.RobotCfg``), and the CASBOT SE tasks (``cfg.casbot``) give
``envs.robots.casbot_se.casbot_se_cfg()``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from envs.mdp import rewards as R
from envs.robots.base import RobotCfg
from envs.sim import SimCfg
from envs.terrain import TerrainCfg


# ----------------------------------------------------------------------------- observations
@dataclass
class NoiseCfg:
    """Gaussian noise (std, physical units) on the actor's proprioceptive input only (paper II.A)."""

    enabled: bool = True
    level: float = 1.0
    dof_pos: float = 0.01  # rad
    dof_vel: float = 1.5  # rad/s
    ang_vel: float = 0.2  # rad/s
    euler: float = 0.05  # rad


@dataclass
class ObservationsCfg:
    """Observation table: frame counts, scales, noise and the height scan. What one frame of each
    group holds, in order, is ``envs.mdp.layout`` (the one table the env, ``policy.json`` and the
    deploy side read; for the CASBOT SE proprio 47, privileged 213, auxiliary 48, state 260)."""

    proprio_frames: int = 15
    privileged_frames: int = 3
    critic_frames: int = 3
    disc_frames: int = 10
    groups: tuple[str, ...] = ("policy", "privileged", "critic")
    """Groups the env emits: subset of policy, privileged, critic, aux, disc_state (the student
    task adds aux and disc_state; the teacher does not pay for storing them)."""
    # scales applied before the network (legged_gym conventions)
    lin_vel_scale: float = 2.0
    ang_vel_scale: float = 0.25
    dof_pos_scale: float = 1.0
    dof_vel_scale: float = 0.05
    command_scale: tuple[float, float, float] = (2.0, 2.0, 0.25)
    force_scale: float = 0.01  # disturbance force [N] -> obs
    torque_scale: float = 0.1  # disturbance torque [Nm] -> obs
    height_map_x: tuple[float, float, int] = (-0.8, 0.8, 17)
    height_map_y: tuple[float, float, int] = (-0.5, 0.5, 11)
    height_map_offset: float | None = None
    """Height map value = clip(base_z - terrain_z - offset, -1, 1): the distance from the terrain
    to the base, centred on the nominal base height (None: the robot's ``base_height_target``)."""
    noise: NoiseCfg = field(default_factory=NoiseCfg)
    clip: float = 100.0


# ----------------------------------------------------------------------------- rewards
@dataclass
class RewardTerm:
    func: Callable
    weight: float
    params: dict = field(default_factory=dict)
    after_clip: bool = False
    """Add this term after the ``only_positive`` clip of the others' sum (legged_gym's rule for its
    termination term), so a penalty here is paid even on a step whose other terms sum below 0."""


def _term(func: Callable, weight: float, after_clip: bool = False, **params) -> RewardTerm:
    return field(default_factory=lambda: RewardTerm(func, weight, dict(params), after_clip))


@dataclass
class RewardsCfg:
    """Reward table (name: formula, weight). Total reward = dt * sum(weight * term).

    The discriminator reward (weight 2e-4, student only) is added by ``tmp_rsl.TMPStudent``.
    """

    base_orientation: RewardTerm = _term(R.base_orientation, 0.5, w=5.0)
    default_joint_pos: RewardTerm = _term(R.default_joint_pos, 0.8, w=2.0, joints=None)
    base_height: RewardTerm = _term(R.base_height, 0.2, target=None, w=100.0)  # None: the robot's target
    velocity_mismatch: RewardTerm = _term(R.velocity_mismatch, 0.5, w=5.0)
    tracking_lin_vel: RewardTerm = _term(R.tracking_lin_vel, 1.4, w=5.0, planar=False)
    tracking_ang_vel: RewardTerm = _term(R.tracking_ang_vel, 1.1, w=5.0, yaw_only=False, filter_s=0.0)
    # The table's max(F - 400, 0, 100) x -0.05 puts its threshold below this robot's weight (46 kg:
    # 451 N) and stops growing at 500 N; this is the paper's source codebases' (EngineAI)
    # (F - 500).clip(0, 350) x -0.02 (docs/actuators.md, "Reward terms").
    contact_forces: RewardTerm = _term(R.contact_forces, -0.02, threshold=500.0, max_excess=350.0)
    contact_pattern: RewardTerm = _term(R.contact_pattern, 1.4, w=float("inf"))
    feet_clearance: RewardTerm = _term(R.feet_clearance, 1.6, w=500.0)
    collision: RewardTerm = _term(R.collision, -0.5, threshold=0.1)
    # The table's second difference plus the source codebases' first difference and magnitude (the
    # table is silent on them; docs/actuators.md).
    action_smoothness: RewardTerm = _term(R.action_smoothness, -0.003, first=1.0, magnitude=0.05)
    joint_acceleration: RewardTerm = _term(R.joint_acceleration, -1e-9)
    joint_torque: RewardTerm = _term(R.joint_torque, -1e-9)
    # The table prints +2e-5 for joint power, a regularisation term; a penalty needs a negative weight.
    joint_power: RewardTerm = _term(R.joint_power, -2e-5)
    # Not in the paper's table (off here, -200 in the default recipe: -4 per fall at dt 0.02):
    # legged_gym's termination penalty, 1 on the step a robot falls or touches the ground with its
    # base (not on time-outs), added after the clip. See envs.mdp.rewards.termination.
    termination: RewardTerm = _term(R.termination, 0.0, after_clip=True)
    # Not in the paper's table, on here (off in the default recipe): the source codebases' terms that
    # pay for walking at the commanded speed (humanoid-gym / EngineAI weights 0.5 and 0.2); under the
    # table's terms alone a teacher learns to stand (docs/ab_outcomes.md, "The actuator model and the
    # reward terms"). See envs.mdp.rewards.track_vel_hard, low_speed.
    track_vel_hard: RewardTerm = _term(R.track_vel_hard, 0.5, w=10.0, linear=0.2)
    low_speed: RewardTerm = _term(R.low_speed, 0.2, low=0.5, high=1.2, min_command=0.1)
    # Not in the paper's table, off: Isaac Lab's biped air-time term (weight 0.25 for H1, threshold
    # 0.4 s, paid only when a move is commanded). See envs.mdp.rewards.feet_air_time.
    feet_air_time: RewardTerm = _term(R.feet_air_time, 0.0, threshold=0.4, min_command=0.1)
    # Not in the paper's table, off: after Isaac Lab's foot-slide penalty (H1 rough: -0.25 beside its
    # tracking 1.0), over the control step. See envs.mdp.rewards.feet_slide.
    feet_slide: RewardTerm = _term(R.feet_slide, 0.0)
    scale_by_dt: bool = True
    """Multiply weights by the control dt (legged_gym convention)."""
    only_positive: bool = True
    """Clip the summed reward at zero (legged_gym/humanoid-gym); keeps early falls from paying."""

    def terms(self) -> dict[str, RewardTerm]:
        return {k: v for k, v in vars(self).items() if isinstance(v, RewardTerm)}


# ----------------------------------------------------------------------------- randomization
@dataclass
class RandomizationCfg:
    """Domain-randomization table: (range, operation). Resampled per world on every reset.

    Interpretations (the table gives ranges, not the mapping onto a simulator):
    - friction: contact friction coefficient mu = 1.0 x U[0.2, 1.3], set on terrain and robot geoms.
    - restitution e = 0 + U[0, 0.4] -> MuJoCo contact damping ratio zeta = -ln e / sqrt(pi^2 + ln^2 e)
      (zeta = 1 for e = 0), the bounce of a mass-spring-damper contact; with
      ``restitution_keeps_stiffness`` the contact time constant becomes timeconst / zeta, so that
      only the damping drops (``envs.mdp.randomization.restitution_solref``).
    - push: every ``push_interval_s`` (table: [8, inf): 8 s, ``push_robots=False`` is inf) a
      velocity change U[-0.4, 0.4] m/s (x, y) and U[-0.6, 0.6] rad/s (3 axes) is applied as a
      base force/torque over ``push_duration_s``; that force/torque is the privileged
      "disturbance" observation.
    - stiffness/damping/torque multipliers scale kp, kd (and the torque limit for the torque one).
    - joint friction / joint damping multiply the motor's Coulomb / viscous friction, which are
      themselves sampled in [0.1, 0.9] Nm and [0.05, 0.1] Nm s/rad.
    - joint armature: sampled directly in [0.008, 0.06] kg m^2 (a multiplier that small makes no sense).
    - lags: the table counts them in "steps" without naming the step. One step is
      ``lag_step_s`` = 1 ms (below); each sampled lag is rounded to this env's physics steps.
    """

    enabled: bool = True
    friction: tuple[float, float] = (0.2, 1.3)  # scaling of mu = 1
    restitution: tuple[float, float] = (0.0, 0.4)  # additive
    restitution_keeps_stiffness: bool = True
    """Restitution lowers the contact's damping at the nominal stiffness (solref timeconst / zeta).
    False: the damping ratio alone changes at the MJCF's time constant, which also stiffens the
    contact (13x at e = 0.4) until a 1 m/s foot impact bounces back at 0.71 instead of 0.4
    (``docs/scripts/restitution_bounce.py``)."""
    push_robots: bool = True
    push_interval_s: float = 8.0
    push_duration_s: float = 0.1
    push_vel_xy: tuple[float, float] = (0.0, 0.4)  # additive, |dv| per axis
    push_ang_vel: tuple[float, float] = (0.0, 0.6)  # additive, |dw| per axis
    base_mass: tuple[float, float] = (-4.0, 4.0)  # additive [kg]
    com_displacement: tuple[float, float] = (-0.06, 0.06)  # additive [m]
    stiffness: tuple[float, float] = (0.8, 1.2)  # scaling
    damping: tuple[float, float] = (0.8, 1.2)  # scaling
    torque: tuple[float, float] = (0.8, 1.2)  # scaling
    link_mass: tuple[float, float] = (0.8, 1.2)  # scaling
    motor_offset: tuple[float, float] = (-0.035, 0.035)  # additive [rad]
    joint_friction: tuple[float, float] = (0.01, 1.15)  # scaling of Coulomb friction
    joint_damping: tuple[float, float] = (0.3, 1.5)  # scaling of viscous friction
    joint_armature: tuple[float, float] = (0.008, 0.06)  # sampled value [kg m^2]
    action_lag: tuple[int, int] = (5, 20)  # table steps of lag_step_s
    obs_motor_lag: tuple[int, int] = (5, 20)
    obs_action_lag: tuple[int, int] = (2, 5)
    obs_imu_lag: tuple[int, int] = (1, 10)
    lag_step_s: float = 0.001
    """Duration of one step of the four lag rows [s]. The paper does not give its simulator step.
    Its reward weights and randomization ranges are those of the humanoid-gym family of Isaac Gym
    codebases, which simulate at 1 ms and advance their lag buffers once per simulator step, so a
    step is 1 ms here: action 5-20 ms, motor obs 5-20 ms, action obs 2-5 ms, IMU 1-10 ms. A lag of
    k table steps becomes round(k x lag_step_s / sim.dt) physics steps (at 5 ms: 1-4, 1-4, 0-1,
    0-2). ``lag_step_s = sim.dt`` (0.005) counts the rows in this env's physics steps (25-100 ms
    of action lag)."""
    coulomb_friction: tuple[float, float] = (0.1, 0.9)  # [Nm]
    viscous_friction: tuple[float, float] = (0.05, 0.1)  # [Nm s/rad]


# ----------------------------------------------------------------------------- commands, gait, control
@dataclass
class CommandsCfg:
    """Velocity commands (vx, vy, yaw rate), uniform in ranges that widen with a curriculum."""

    resample_time_s: float = 10.0
    lin_vel_limit: float = 1.5
    """Final |vx|, |vy| range [m/s] (paper: [-1.5, 1.5])."""
    yaw_limit: float = 1.0
    init_lin_vel: float = 0.5
    init_yaw: float = 0.5
    curriculum: bool = True
    curriculum_step: float = 0.1
    """Widen the ranges by this much when finished episodes track well."""
    curriculum_threshold: float = 0.8
    """Widen when mean lin-vel tracking of finished episodes > threshold x its maximum."""
    curriculum_interval_s: float = 20.0
    """At most one widening per this many seconds of env time (legged_gym: once per episode
    length). Finished episodes report on commands drawn up to an episode earlier, so a shorter
    interval widens again before the last widening shows in the tracking. 0: at every step where
    the tracking is good. It is also the length of the window that each decision averages over
    (the mean of every time-out in it)."""
    zero_below: float = 0.1
    """Commands with |v_xy| below this are zeroed (standing)."""
    heading_command: bool = False
    """legged_gym / Isaac Lab heading mode: each resample draws a target heading, uniform in
    [-pi, pi], instead of a yaw rate. The yaw-rate command is then recomputed every control step
    as ``clip(heading_stiffness x wrap(heading - yaw), +-yaw range)``. That recomputed rate is
    what the policy observes and what the tracking reward uses, so paths run straight once the
    robot has turned. Off (default): the paper's uniform yaw-rate commands."""
    heading_stiffness: float = 0.5
    """Gain from heading error [rad] to yaw-rate command [rad/s] in heading mode."""
    standing_share: float = 0.0
    """Share of the draws that command standing still (vx = vy = yaw rate = 0; mjlab: 0.1)."""
    forward_share: float = 0.0
    """Share of the draws that command walking straight ahead: vx uniform in
    ``[forward_min, forward range]``, vy = yaw rate = 0 (mjlab: 0.2). In heading mode these
    worlds and the standing ones get a yaw-rate command of 0."""
    forward_min: float = 0.3
    """Slowest forward-only command [m/s] (``forward_share``; capped at the forward range)."""
    curriculum_axes: str = "all"
    """What the command curriculum widens. ``"all"``: |vx|, |vy| and the yaw rate together.
    ``"forward"``: the forward range (vx > 0) alone, as legged_gym's rule; backward, lateral
    and yaw-rate commands keep their initial ranges. ``"forward_first"``: the forward range alone
    until it reaches ``lin_vel_limit``, then the backward and lateral range and the yaw rate
    together, up to the paper's training ranges (the same widenings as ``"forward"`` until then)."""
    curriculum_term: str = "tracking_lin_vel"
    """The reward term whose per-second episode mean gates the command curriculum."""
    curriculum_stages: tuple[tuple[int, float, float, float], ...] = ()
    """Command ranges by training time, beside the tracking gate (mjlab's velocity task opens its
    ranges at fixed step counts). Each ``(steps, forward, lin, yaw)``: once the env has taken
    ``steps`` steps, the forward range, the backward and lateral range and the yaw-rate range are at
    least these [m/s, m/s, rad/s]; the gate widens on from there. The env's steps are the clock:
    ``num_steps_per_env`` (24) per PPO iteration plus the in-training evaluation's ``eval_steps``
    (100 every 100 iterations by default), about 25 per iteration. Under ``curriculum_axes == "all"``
    forward and lin are one range (the larger of the two holds). Steps increase from stage to
    stage; ranges are at most the limits; ignored while ``curriculum`` is off. A
    ``curriculum_threshold`` above 1 turns the gate off: the stages alone. Empty: the gate alone."""


@dataclass
class GaitCfg:
    cycle_time: float = 0.8
    ds_fraction: float = 0.2
    """Total double-support share of a cycle (two DS phases of 0.1 each)."""
    swing_height: float = 0.1
    """Apex of the quintic swing-foot reference [m]."""
    still_command: float = 0.0
    """A world whose command has a planar norm [m/s] and a |yaw rate| [rad/s] both at most this
    stands: its gait phase is held at 0 (both feet in stance, no swing target, clock input (0, 1)),
    so ``contact_pattern`` pays for both feet down instead of stepping in place and
    ``feet_clearance`` pays nothing (mujoco_playground #77, TienKung-Lab #25: gate the gait terms on
    the command, zero the phase when standing). Once a move is commanded the clock reads the phase
    of the steps since the reset again, which can be mid-swing. In heading mode the yaw-rate command
    follows the heading error, so a world without a planar command stands only while that rate is
    small. 0: the clock always runs (the paper)."""


@dataclass
class ControlCfg:
    """PD position control of the leg joints: ``q* = q0 + action_scale_j * a + motor offset``.

    The paper says only that actions pass through a PD controller. Its gains follow mjlab's rule
    (``envs.robots.actuators.derived_actuators``, table in resources/robots/casbot_se/README.md):
    per joint ``kp = armature w^2`` with ``w = 2 pi natural_freq_hz``, ``kd = 2 damping_ratio
    armature w``, and ``action_scale_j = action_scale x torque_limit_j / kp_j``, so that one action
    unit of position error asks for a quarter of the joint's torque limit.
    """

    actuator: str = "derived"
    """"derived": gains from each drive's reflected inertia (above). "stiff": the robot's hand-tuned
    servos, ``MotorCfg.stiff_kp`` / ``stiff_kd`` (the CASBOT SE's 120-600 Nm/rad hold it up under PD
    alone), with ``action_scale`` rad per action unit for every joint."""
    action_scale: float = 0.25
    """"derived": share of the torque limit that one action unit of position error commands.
    "stiff": joint-target offset per action unit [rad]."""
    natural_freq_hz: float = 10.0
    """Natural frequency of each drive's position loop with the rotor alone ("derived")."""
    damping_ratio: float = 2.0
    """Damping ratio of that loop ("derived"; > 1: overdamped, as mjlab's 2.0)."""
    clip_actions: float = 18.0
    contact_threshold: float = 5.0
    """Foot touch force [N] above which a foot counts as in contact (I_d)."""


@dataclass
class TerminationCfg:
    min_base_height: float = 0.5
    """Fall: base height above terrain below this [m]."""
    max_tilt: float = 1.0
    """Fall: |roll| or |pitch| above this [rad]."""
    base_contact_force: float = 1.0
    """Base contact: pelvis touch force above this [N]."""
    max_joint_vel: float = 100.0
    """Fault: any |qvel| above this [rad/s, m/s] is treated as a diverged world."""


@dataclass
class EnvCfg:
    """Everything one env instance needs. ``num_envs`` 10240 in the paper."""

    num_envs: int = 4096
    episode_length_s: float = 20.0
    seed: int = 0
    robot: RobotCfg = field(kw_only=True)
    """The humanoid (``envs.robots``): MJCF, leg joints, parts, drives, mirror. The task gives it
    (``EnvCfg(robot=...)``; the CASBOT SE tasks: ``cfg.casbot.casbot_se_env_cfg``)."""
    sim: SimCfg = field(default_factory=SimCfg)
    terrain: TerrainCfg = field(default_factory=TerrainCfg)
    observations: ObservationsCfg = field(default_factory=ObservationsCfg)
    rewards: RewardsCfg = field(default_factory=RewardsCfg)
    randomization: RandomizationCfg = field(default_factory=RandomizationCfg)
    commands: CommandsCfg = field(default_factory=CommandsCfg)
    gait: GaitCfg = field(default_factory=GaitCfg)
    control: ControlCfg = field(default_factory=ControlCfg)
    termination: TerminationCfg = field(default_factory=TerminationCfg)
    static_friction: float = 0.6
    spawn_xy_range: float = 0.5
    """Spawn offset from the block centre, U[-r, r] per axis [m]."""
    env_id_offset: int = 0
    """Global index of this process's first env (multi-GPU: rank x num_envs): env ``i`` starts in
    terrain column ``(i + env_id_offset) % num_terrains``, so the ranks together cover the columns."""
