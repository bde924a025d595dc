"""The leg servos of a robot (``cfg.control``): per-joint gains, torque limits, armature, action scale.

``derived_actuators`` (the default) derives every gain from the drive's reflected inertia, mjlab's
rule for its G1; ``stiff_actuators`` are the robot's hand-tuned servos (an ablation). Both read the
drives of a ``RobotCfg`` (``robot.motors``) and give an ``ActuatorTable`` in action order, which
``apply_actuators`` writes into the MJCF before it is compiled. ``docs/actuators.md`` explains it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from envs.robots.base import RobotCfg


@dataclass
class ActuatorTable:
    """Per-joint actuator parameters in action order, each an array of shape ``(J,)``."""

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

    def rows(self, joints: tuple[str, ...]) -> list[dict[str, float | str]]:
        """One dict per joint (name and the five values), for docs and exports."""
        keys = ("kp", "kd", "armature", "torque_limit", "action_scale")
        return [{"joint": j, **{k: float(getattr(self, k)[i]) for k in keys}} for i, j in enumerate(joints)]


def derived_actuators(
    robot: RobotCfg, natural_freq_hz: float = 10.0, damping_ratio: float = 2.0, torque_fraction: float = 0.25
) -> ActuatorTable:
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
    motors = [robot.motor(j) for j in robot.joints]
    arm = np.array([m.armature for m in motors])
    limit = np.array([m.torque_limit for m in motors])
    kp = arm * w**2
    kd = 2.0 * damping_ratio * arm * w
    return ActuatorTable(kp=kp, kd=kd, armature=arm, torque_limit=limit, action_scale=torque_fraction * limit / kp)


def stiff_actuators(robot: RobotCfg, action_scale: float = 0.25) -> ActuatorTable:
    """The robot's hand-tuned stiff servos (``MotorCfg.stiff_kp`` / ``stiff_kd``, every joint's
    armature ``robot.stiff_armature``) with one action scale [rad] for every joint."""
    motors = [robot.motor(j) for j in robot.joints]
    missing = [j for j, m in zip(robot.joints, motors, strict=True) if m.stiff_kp <= 0]
    if missing:
        raise ValueError(f"control.actuator='stiff': robot {robot.name!r} has no stiff servo gains for {missing}")
    kp = np.array([m.stiff_kp for m in motors])
    kd = np.array([m.stiff_kd for m in motors])
    limit = np.array([m.torque_limit for m in motors])
    n = robot.num_joints
    return ActuatorTable(kp, kd, np.full(n, robot.stiff_armature), limit, np.full(n, float(action_scale)))


def actuator_table(
    robot: RobotCfg,
    model: str,
    action_scale: float = 0.25,
    natural_freq_hz: float = 10.0,
    damping_ratio: float = 2.0,
) -> ActuatorTable:
    """The actuator table of ``cfg.control``: ``model`` "derived" or "stiff" (see ``ControlCfg``)."""
    if model == "derived":
        return derived_actuators(robot, natural_freq_hz, damping_ratio, action_scale)
    if model == "stiff":
        return stiff_actuators(robot, action_scale)
    raise ValueError(f"control.actuator must be 'derived' or 'stiff', got {model!r}")


def apply_actuators(spec: mujoco.MjSpec, robot: RobotCfg, table: ActuatorTable) -> None:
    """Write the table into the MJCF's position servos and leg joints (before compiling)."""
    servo = {a.target: a for a in spec.actuators}
    missing = [j for j in robot.joints if j not in servo]
    if missing:
        raise ValueError(f"robot {robot.name!r}: the MJCF has no actuator on the leg joints {missing}")
    for i, j in enumerate(robot.joints):
        act = servo[j]
        kp, kd, lim = float(table.kp[i]), float(table.kd[i]), float(table.torque_limit[i])
        act.gainprm[0] = kp
        act.biasprm[1] = -kp
        act.biasprm[2] = -kd
        act.forcerange = [-lim, lim]
        spec.joint(j).armature = float(table.armature[i])


def leg_inertia(mjm: mujoco.MjModel, robot: RobotCfg) -> np.ndarray:
    """Inertia each leg joint drives at the robot's keyframe, without its armature [kg m^2], ``(J,)``:
    the joint's diagonal entry of the joint-space mass matrix (the distal chain, free base)."""
    d = mujoco.MjData(mjm)
    d.qpos[:] = mjm.key_qpos[mjm.key(robot.keyframe).id]
    mujoco.mj_forward(mjm, d)
    full = np.zeros((mjm.nv, mjm.nv))
    mujoco.mj_fullM(mjm, d, full)
    dof = [mjm.jnt_dofadr[mjm.joint(j).id] for j in robot.joints]
    return np.diag(full)[dof] - mjm.dof_armature[dof]


def stability_margin(
    table: ActuatorTable, link_inertia: np.ndarray, dt: float, kp_scale: float = 1.0, armature: float | None = None
) -> np.ndarray:
    """Discrete-time margin ``w dt`` of each joint's position loop, ``(J,)``.

    ``w = sqrt(kp_scale kp / (I_link + armature))`` is the undamped natural frequency of the joint
    under its PD servo; MuJoCo integrates the kp term explicitly (implicitfast treats only the
    velocity terms implicitly), and the explicit update of an oscillator diverges above ``w dt = 2``.
    ``armature`` replaces the table's (a randomization extreme); ``kp_scale`` the stiffness and
    torque multipliers at their extreme.
    """
    arm = table.armature if armature is None else np.full_like(table.armature, armature)
    return np.sqrt(kp_scale * table.kp / (link_inertia + arm)) * dt
