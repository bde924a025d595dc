"""A humanoid as config: what the env, the mirror and the deploy side need to know about a robot.

``RobotCfg`` names the robot's MJCF and, by their MJCF names, the parts the env reads: the leg
joints in action order, the base body, the feet, the touch sensors and the standing keyframe; it
gives the default pose, the nominal mass and base height, each leg drive (``MotorCfg``) and the
left-right mirror of the joints. ``envs.robots.casbot_se.casbot_se_cfg`` is the CASBOT SE's;
``docs/robots.md`` says how to describe another robot.

What the MJCF must contain: a free joint on the base body (the first joint of the model), one
position actuator per leg joint in the order of ``RobotCfg.joints`` and no other actuator, the
named sites and touch sensors, and the keyframe (whose leg joints hold ``default_joint_pos``).
:func:`check_model` checks it when the env builds the model.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[2]
"""Relative ``RobotCfg.mjcf`` paths start here (the repository root)."""


@dataclass
class MotorCfg:
    """One drive class of the legs: the joints it drives and its physical parameters.

    The env's actuator model (``envs.robots.actuators``, ``cfg.control``) derives the servo gains
    from ``armature`` and ``torque_limit``; ``stiff_kp`` / ``stiff_kd`` are hand-tuned servo gains
    for the ``control.actuator = "stiff"`` ablation (0: the robot has none).
    """

    joints: tuple[str, ...] = ()
    """Leg joints (MJCF names) driven by a motor of this class."""
    armature: float = 0.0
    """Reflected rotor inertia at the joint [kg m^2] (rotor inertia x gear ratio^2)."""
    torque_limit: float = 0.0
    """Peak joint torque [Nm]."""
    stiff_kp: float = 0.0
    """Position gain of the stiff-servo ablation [Nm/rad]."""
    stiff_kd: float = 0.0
    """Velocity gain of the stiff-servo ablation [Nm s/rad]."""


@dataclass
class RobotCfg:
    """A biped humanoid for the locomotion env, its parts named as in its MJCF.

    The observation layout follows from it: with ``J = len(joints)`` the proprioceptive frame is
    ``11 + 3 J`` wide and the privileged frame ``14 + J + height points`` (``envs.mdp.layout``).
    """

    name: str = ""
    mjcf: str = ""
    """The robot's MJCF file; a relative path starts at the repository root (``REPO_ROOT``)."""
    joints: tuple[str, ...] = ()
    """Actuated leg joints in action order (== the order of the MJCF's position actuators)."""
    default_joint_pos: tuple[float, ...] = ()
    """Default pose of ``joints`` [rad]: the PD targets of a zero action; the keyframe's leg joints."""
    keyframe: str = "stand"
    """MJCF keyframe every episode starts from (base height, pose of every joint)."""
    base_body: str = ""
    """The floating base (free joint): pushes, base mass randomization, the base state."""
    imu_site: str = ""
    """Site of the IMU on the base (the deploy side reads the orientation and gyro there)."""
    foot_sites: tuple[str, str] = ("", "")
    """Sole sites (left, right): foot heights above the terrain (swing-foot clearance)."""
    foot_touch: tuple[str, str] = ("", "")
    """Touch sensors of the feet (left, right): contact states I_d and contact forces."""
    collision_touch: tuple[str, ...] = ()
    """Touch sensors of the non-foot collision geoms (collision penalty)."""
    termination_touch: tuple[str, ...] = ()
    """Touch sensors whose contact ends an episode (base contact)."""
    nominal_mass: float = 0.0
    """Total mass [kg]: the privileged body-weight entry is the (randomized) total mass over this."""
    base_height_target: float = 0.0
    """Standing base height above the terrain [m]: the ``base_height`` reward's target and the
    height scan's offset unless the config sets them (``None`` there)."""
    motors: tuple[MotorCfg, ...] = ()
    """The leg drives: every joint in exactly one ``MotorCfg``."""
    stiff_armature: float = 0.02
    """Armature of every leg joint under the stiff-servo ablation [kg m^2]."""
    leg_prefixes: tuple[str, str] = ("left_", "right_")
    """Name prefixes of the left and the right leg's joints (a term can find each leg's
    hip pitch, knee and ankle pitch as ``prefix + "hip_pitch"`` and so on)."""
    mirror_joints: tuple[str, ...] = ()
    """Mirror partner of each joint of ``joints`` (the same joint of the other leg), in action order."""
    mirror_sign: tuple[float, ...] = ()
    """Sign of each joint under the left-right mirror: -1 for joints about the x or z axis (roll,
    yaw), +1 about the y axis (pitch, knee), when both legs share their joint axes."""

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    @property
    def mjcf_path(self) -> Path:
        """``mjcf`` as a path (relative ones from the repository root)."""
        p = Path(self.mjcf)
        return p if p.is_absolute() else REPO_ROOT / p

    def motor(self, joint: str) -> MotorCfg:
        """The ``MotorCfg`` that drives ``joint``."""
        for m in self.motors:
            if joint in m.joints:
                return m
        raise ValueError(f"robot {self.name!r}: no motor drives joint {joint!r} (robot.motors)")

    def mirror_perm(self) -> list[int]:
        """``mirror_joints`` as indices into ``joints``: the mirror of action ``i`` is ``sign[i] a[perm[i]]``."""
        return [self.joints.index(j) for j in self.mirror_joints]

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first inconsistency of the description (no model needed)."""
        who = f"robot {self.name!r}"
        n = self.num_joints
        if n == 0 or len(set(self.joints)) != n:
            raise ValueError(f"{who}: joints must be distinct leg joint names, got {list(self.joints)}")
        for key in ("default_joint_pos", "mirror_joints", "mirror_sign"):
            if len(getattr(self, key)) != n:
                raise ValueError(f"{who}: {key} has {len(getattr(self, key))} entries, joints {n}")
        unknown = [j for j in self.mirror_joints if j not in self.joints]
        if unknown:
            raise ValueError(f"{who}: mirror_joints {unknown} are not leg joints")
        perm = self.mirror_perm()
        if sorted(perm) != list(range(n)) or any(perm[p] != i for i, p in enumerate(perm)):
            raise ValueError(f"{who}: mirror_joints must pair the joints (each the other's mirror partner)")
        if any(s not in (-1.0, 1.0) for s in self.mirror_sign):
            raise ValueError(f"{who}: mirror_sign entries must be +1 or -1, got {list(self.mirror_sign)}")
        for j in self.joints:
            owners = [m for m in self.motors if j in m.joints]
            if len(owners) != 1:
                raise ValueError(f"{who}: joint {j!r} is in {len(owners)} of robot.motors (needs exactly one)")
        extra = [j for m in self.motors for j in m.joints if j not in self.joints]
        if extra:
            raise ValueError(f"{who}: robot.motors name joints that are not leg joints: {extra}")
        bad = [m.joints for m in self.motors if m.armature <= 0 or m.torque_limit <= 0]
        if bad:
            raise ValueError(f"{who}: motors of {bad} need armature > 0 and torque_limit > 0")
        if self.nominal_mass <= 0 or self.base_height_target <= 0:
            raise ValueError(f"{who}: nominal_mass and base_height_target must be > 0")
        if not self.base_body or not all(self.foot_sites) or not all(self.foot_touch):
            raise ValueError(f"{who}: base_body, foot_sites and foot_touch must be named")


def mirror_by_name(
    joints: tuple[str, ...], prefixes: tuple[str, str] = ("left_", "right_"), flip: tuple[str, ...] = ("yaw", "roll")
) -> tuple[tuple[str, ...], tuple[float, ...]]:
    """``(mirror_joints, mirror_sign)`` of ``joints`` named ``prefix + part``: ``left_knee`` pairs
    with ``right_knee``; a joint whose part contains one of ``flip`` changes sign (roll and yaw
    joints, when both legs share their axes)."""
    mirror, sign = [], []
    left, right = prefixes
    for j in joints:
        if j.startswith(left):
            part, other = j[len(left) :], right
        elif j.startswith(right):
            part, other = j[len(right) :], left
        else:
            raise ValueError(f"joint {j!r} starts with neither leg prefix {prefixes}")
        mirror.append(other + part)
        sign.append(-1.0 if any(f in part for f in flip) else 1.0)
    return tuple(mirror), tuple(sign)


def motors_by_class(
    classes: dict[str, MotorCfg], prefixes: tuple[str, str] = ("left_", "right_")
) -> tuple[MotorCfg, ...]:
    """One ``MotorCfg`` per joint class (``"knee"``) driving that class's joint of both legs
    (``prefix + class``): ``classes`` maps a class to its motor (whose ``joints`` are ignored)."""
    return tuple(replace(m, joints=tuple(p + c for p in prefixes)) for c, m in classes.items())


# ----------------------------------------------------------------------------- the compiled model
def check_model(robot: RobotCfg, mjm: mujoco.MjModel) -> None:
    """Raise ``ValueError`` where the compiled model lacks what ``robot`` names or the env assumes."""
    who = f"robot {robot.name!r} ({robot.mjcf})"

    def need(kind: str, names) -> None:
        obj = {"joint": mujoco.mjtObj.mjOBJ_JOINT, "body": mujoco.mjtObj.mjOBJ_BODY, "site": mujoco.mjtObj.mjOBJ_SITE}
        obj |= {"sensor": mujoco.mjtObj.mjOBJ_SENSOR, "keyframe": mujoco.mjtObj.mjOBJ_KEY}
        missing = [x for x in names if mujoco.mj_name2id(mjm, obj[kind], x) < 0]
        if missing:
            raise ValueError(f"{who}: the MJCF has no {kind} {', '.join(map(repr, missing))}")

    need("joint", robot.joints)
    need("body", [robot.base_body])
    need("site", list(robot.foot_sites) + ([robot.imu_site] if robot.imu_site else []))
    need("sensor", list(robot.foot_touch) + list(robot.collision_touch) + list(robot.termination_touch))
    need("keyframe", [robot.keyframe])
    base = mjm.body(robot.base_body).id
    if mjm.njnt == 0 or mjm.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE or mjm.jnt_bodyid[0] != base:
        raise ValueError(f"{who}: the first joint of the model must be a free joint on {robot.base_body!r}")
    hinge = [j for j in robot.joints if mjm.jnt_type[mjm.joint(j).id] != mujoco.mjtJoint.mjJNT_HINGE]
    if hinge:
        raise ValueError(f"{who}: leg joints {hinge} are not hinge joints")
    targets = [mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_JOINT, int(j)) for j in mjm.actuator_trnid[:, 0]]
    if targets != list(robot.joints):
        raise ValueError(
            f"{who}: the MJCF's actuators must be one position servo per leg joint in action order "
            f"{list(robot.joints)}; they drive {targets}"
        )
    key = mjm.key(robot.keyframe).id
    adr = [mjm.jnt_qposadr[mjm.joint(j).id] for j in robot.joints]
    pose = mjm.key_qpos[key][adr]
    if not np.allclose(pose, robot.default_joint_pos, atol=1e-6):
        raise ValueError(
            f"{who}: keyframe {robot.keyframe!r} holds the leg joints at {pose.tolist()}, "
            f"default_joint_pos is {list(robot.default_joint_pos)}"
        )
