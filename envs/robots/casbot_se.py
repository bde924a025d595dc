"""CASBOT SE robot description for the env: file, joint order, default pose, model assembly."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from envs.terrain import Terrain

ROBOT_XML = Path(__file__).resolve().parents[2] / "resources" / "robots" / "casbot_se" / "casbot_se.xml"

LEG_JOINTS = (
    "left_hip_yaw",
    "left_hip_roll",
    "left_hip_pitch",
    "left_knee",
    "left_ankle_pitch",
    "left_ankle_roll",
    "right_hip_yaw",
    "right_hip_roll",
    "right_hip_pitch",
    "right_knee",
    "right_ankle_pitch",
    "right_ankle_roll",
)
"""Actuated joints, in action order (== actuator order in the MJCF)."""

DEFAULT_JOINT_POS = np.array([0.0, 0.0, -0.25, 0.5, -0.25, 0.0] * 2, dtype=np.float32)
"""Default standing pose [rad] (the MJCF keyframe "stand")."""

BASE_BODY = "base_link"
FOOT_BODIES = ("left_foot", "right_foot")
FOOT_SITES = ("left_sole", "right_sole")
FOOT_TOUCH = ("left_foot_touch", "right_foot_touch")
"""Touch sensors of the feet (contact detection I_d and contact forces)."""
COLLISION_TOUCH = ("pelvis_touch", "left_knee_touch", "right_knee_touch", "left_shin_touch", "right_shin_touch")
"""Touch sensors of non-foot collision geoms (collision penalty)."""
TERMINATION_TOUCH = ("pelvis_touch",)
"""Touch sensors whose contact ends an episode (base contact)."""
FOOT_GEOM_PREFIXES = ("left_foot_col", "right_foot_col")


# ----------------------------------------------------------------------------- actuators
@dataclass(frozen=True)
class Motor:
    """One actuator class of the leg: its gearbox's reflected rotor inertia and its peak torque."""

    armature: float
    """Reflected rotor inertia at the joint [kg m^2] (rotor inertia x gear ratio^2)."""
    torque_limit: float
    """Peak joint torque [Nm]."""


MOTORS: dict[str, Motor] = {
    # The CASBOT SE's drives are not published: the classes follow the torque limits of the authored
    # model (80 / 160 / 200 / 100 / 40 Nm) with reflected inertias of the range that humanoid drives of
    # that torque class have (Unitree G1's 88 Nm / 139 Nm drives: 0.010 / 0.025 kg m^2, mjlab
    # g1_constants.py) and that the paper's armature randomization [0.008, 0.06] kg m^2 brackets.
    "hip_yaw": Motor(armature=0.012, torque_limit=80.0),
    "hip_roll": Motor(armature=0.025, torque_limit=160.0),
    "hip_pitch": Motor(armature=0.025, torque_limit=160.0),
    "knee": Motor(armature=0.035, torque_limit=200.0),
    "ankle_pitch": Motor(armature=0.012, torque_limit=100.0),
    "ankle_roll": Motor(armature=0.008, torque_limit=40.0),
}
"""Motor of each joint class (a leg joint's name without its ``left_`` / ``right_`` prefix)."""

STIFF_SERVOS = {
    # (kp [Nm/rad], kd [Nm s/rad]) per joint class: hand-tuned so that the robot stands at the default
    # pose under PD alone; kept as the ``control.actuator = "stiff"`` ablation (every joint armature 0.02)
    "hip_yaw": (300.0, 6.0),
    "hip_roll": (400.0, 8.0),
    "hip_pitch": (400.0, 8.0),
    "knee": (600.0, 10.0),
    "ankle_pitch": (600.0, 8.0),
    "ankle_roll": (120.0, 3.0),
}
STIFF_ARMATURE = 0.02


def joint_class(joint: str) -> str:
    """``left_knee`` -> ``knee``."""
    return joint.split("_", 1)[1]


@dataclass
class ActuatorTable:
    """Per-joint actuator parameters in action order, each an array of shape ``(12,)``."""

    kp: np.ndarray
    """Position gain [Nm/rad]."""
    kd: np.ndarray
    """Velocity gain [Nm s/rad]."""
    armature: np.ndarray
    """Reflected inertia [kg m^2] (the MuJoCo joint armature)."""
    torque_limit: np.ndarray
    """Torque limit [Nm] (the actuator's forcerange)."""
    action_scale: np.ndarray
    """Joint-target offset per action unit [rad]: q* = q0 + action_scale * a + motor offset."""

    def rows(self, joints: tuple[str, ...] = LEG_JOINTS) -> list[dict[str, float | str]]:
        """One dict per joint (name and the five values), for docs and exports."""
        keys = ("kp", "kd", "armature", "torque_limit", "action_scale")
        return [{"joint": j, **{k: float(getattr(self, k)[i]) for k in keys}} for i, j in enumerate(joints)]


def derived_actuators(natural_freq_hz: float = 10.0, damping_ratio: float = 2.0, torque_fraction: float = 0.25):
    """Gains from the reflected inertia (mjlab's rule for its G1, ``g1_constants.py``).

    With ``w = 2 pi natural_freq_hz``: ``kp = armature w^2`` (the rotor alone would ring at
    ``natural_freq_hz`` under the position loop), ``kd = 2 damping_ratio armature w``, and the
    action scale ``torque_fraction x torque_limit / kp`` so that one action unit of position error
    asks for ``torque_fraction`` of the joint's torque limit.
    """
    if natural_freq_hz <= 0 or damping_ratio < 0 or torque_fraction <= 0:
        raise ValueError(
            "control: natural_freq_hz and action_scale must be > 0 and damping_ratio >= 0, got "
            f"{natural_freq_hz}, {torque_fraction}, {damping_ratio}"
        )
    w = 2.0 * math.pi * natural_freq_hz
    motors = [MOTORS[joint_class(j)] for j in LEG_JOINTS]
    arm = np.array([m.armature for m in motors])
    limit = np.array([m.torque_limit for m in motors])
    kp = arm * w**2
    kd = 2.0 * damping_ratio * arm * w
    return ActuatorTable(kp=kp, kd=kd, armature=arm, torque_limit=limit, action_scale=torque_fraction * limit / kp)


def stiff_actuators(action_scale: float = 0.25) -> ActuatorTable:
    """The hand-tuned stiff servos (``STIFF_SERVOS``) with one action scale [rad] for every joint."""
    kp = np.array([STIFF_SERVOS[joint_class(j)][0] for j in LEG_JOINTS])
    kd = np.array([STIFF_SERVOS[joint_class(j)][1] for j in LEG_JOINTS])
    limit = np.array([MOTORS[joint_class(j)].torque_limit for j in LEG_JOINTS])
    n = len(LEG_JOINTS)
    return ActuatorTable(kp, kd, np.full(n, STIFF_ARMATURE), limit, np.full(n, float(action_scale)))


def actuator_table(
    model: str, action_scale: float = 0.25, natural_freq_hz: float = 10.0, damping_ratio: float = 2.0
) -> ActuatorTable:
    """The actuator table of ``cfg.control``: ``model`` "derived" or "stiff" (see ``ControlCfg``)."""
    if model == "derived":
        return derived_actuators(natural_freq_hz, damping_ratio, action_scale)
    if model == "stiff":
        return stiff_actuators(action_scale)
    raise ValueError(f"control.actuator must be 'derived' or 'stiff', got {model!r}")


def apply_actuators(spec: mujoco.MjSpec, table: ActuatorTable) -> None:
    """Write the table into the MJCF's position servos and leg joints (before compiling)."""
    for i, j in enumerate(LEG_JOINTS):
        act = spec.actuator(j)
        kp, kd, lim = float(table.kp[i]), float(table.kd[i]), float(table.torque_limit[i])
        act.gainprm[0] = kp
        act.biasprm[1] = -kp
        act.biasprm[2] = -kd
        act.forcerange = [-lim, lim]
        spec.joint(j).armature = float(table.armature[i])


def leg_inertia(mjm: mujoco.MjModel) -> np.ndarray:
    """Inertia each leg joint drives at the default pose, without its armature [kg m^2], ``(12,)``:
    the joint's diagonal entry of the joint-space mass matrix (the distal chain, free base)."""
    d = mujoco.MjData(mjm)
    d.qpos[:] = mjm.qpos0
    d.qpos[2] = 1.105
    adr = [mjm.jnt_qposadr[mjm.joint(j).id] for j in LEG_JOINTS]
    d.qpos[adr] = DEFAULT_JOINT_POS
    mujoco.mj_forward(mjm, d)
    full = np.zeros((mjm.nv, mjm.nv))
    mujoco.mj_fullM(mjm, d, full)
    dof = [mjm.jnt_dofadr[mjm.joint(j).id] for j in LEG_JOINTS]
    return np.diag(full)[dof] - mjm.dof_armature[dof]


def stability_margin(
    table: ActuatorTable, link_inertia: np.ndarray, dt: float, kp_scale: float = 1.0, armature: float | None = None
) -> np.ndarray:
    """Discrete-time margin ``w dt`` of each joint's position loop, ``(12,)``.

    ``w = sqrt(kp_scale kp / (I_link + armature))`` is the undamped natural frequency of the joint
    under its PD servo; MuJoCo integrates the kp term explicitly (implicitfast treats only the
    velocity terms implicitly), and the explicit update of an oscillator diverges above ``w dt = 2``.
    ``armature`` replaces the table's (a randomization extreme); ``kp_scale`` the stiffness and
    torque multipliers at their extreme.
    """
    arm = table.armature if armature is None else np.full_like(table.armature, armature)
    return np.sqrt(kp_scale * table.kp / (link_inertia + arm)) * dt


def build_model(
    terrain: Terrain, static_friction: float = 0.6, actuators: ActuatorTable | None = None
) -> mujoco.MjModel:
    """Robot MJCF plus the terrain (heightfield, or a plane for the flat variant), compiled.

    ``static_friction`` is the nominal terrain friction (environment table: 0.6); the robot's
    geoms carry friction 1.0 and MuJoCo takes the max of the pair, so the sampled robot friction
    (domain randomization) sets the contact friction. ``actuators`` (default: the derived table)
    sets the leg servos' gains, torque limits and the joints' armature.
    """
    spec = mujoco.MjSpec.from_file(str(ROBOT_XML))
    apply_actuators(spec, actuators if actuators is not None else derived_actuators())
    world = spec.worldbody
    if terrain.cfg.kind == "flat":
        g = world.add_geom()
        g.name = "terrain"
        g.type = mujoco.mjtGeom.mjGEOM_PLANE
        g.size = [0, 0, 0.05]
        g.pos = [terrain.size_x / 2, terrain.size_y / 2, 0.0]
        _terrain_contact(g, static_friction)
        return spec.compile()
    tiles = terrain.mujoco_hfields()  # see TerrainCfg.hfield_tile_blocks
    for i, (data, size, pos, nrow, ncol) in enumerate(tiles):
        name = "terrain" if len(tiles) == 1 else f"terrain_{i}"
        hf = spec.add_hfield()
        hf.name = name
        hf.nrow, hf.ncol = nrow, ncol
        hf.size = size
        hf.userdata = data.astype(np.float32).tolist()
        g = world.add_geom()
        g.name = name
        g.type = mujoco.mjtGeom.mjGEOM_HFIELD
        g.hfieldname = name
        g.pos = pos
        _terrain_contact(g, static_friction)
    return spec.compile()


def _terrain_contact(g, static_friction: float) -> None:
    g.contype = 0
    g.conaffinity = 1
    g.condim = 3
    g.friction = [static_friction, 0.005, 0.0001]
    g.rgba = [0.55, 0.6, 0.65, 1.0]
