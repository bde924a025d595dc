"""The CASBOT SE humanoid as a ``RobotCfg`` (``casbot_se_cfg``): its MJCF, joints, pose, parts and drives.

The model is authored for this project from the TMP paper's description (1.65 m, 46 kg, 12 position-
controlled leg joints); ``resources/robots/casbot_se/README.md`` lists every assumed dimension.
"""

from __future__ import annotations

from envs.robots.base import REPO_ROOT, MotorCfg, RobotCfg, mirror_by_name, motors_by_class

ROBOT_XML = REPO_ROOT / "resources" / "robots" / "casbot_se" / "casbot_se.xml"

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

DEFAULT_JOINT_POS = (0.0, 0.0, -0.25, 0.5, -0.25, 0.0) * 2
"""Default standing pose [rad] (the MJCF keyframe "stand")."""

BASE_BODY = "base_link"
FOOT_SITES = ("left_sole", "right_sole")
FOOT_TOUCH = ("left_foot_touch", "right_foot_touch")
"""Touch sensors of the feet (contact detection I_d and contact forces)."""
COLLISION_TOUCH = ("pelvis_touch", "left_knee_touch", "right_knee_touch", "left_shin_touch", "right_shin_touch")
"""Touch sensors of non-foot collision geoms (collision penalty)."""
TERMINATION_TOUCH = ("pelvis_touch",)
"""Touch sensors whose contact ends an episode (base contact)."""

MOTORS: dict[str, MotorCfg] = {
    # The CASBOT SE's drives are not published: the classes follow the torque limits of the authored
    # model (80 / 160 / 200 / 100 / 40 Nm) with reflected inertias of the range that humanoid drives of
    # that torque class have (Unitree G1's 88 Nm / 139 Nm drives: 0.010 / 0.025 kg m^2, mjlab
    # g1_constants.py) and that the paper's armature randomization [0.008, 0.06] kg m^2 brackets.
    # stiff_kp / stiff_kd: hand-tuned so that the robot stands at the default pose under PD alone;
    # kept as the ``control.actuator = "stiff"`` ablation (every joint armature STIFF_ARMATURE).
    "hip_yaw": MotorCfg(armature=0.012, torque_limit=80.0, stiff_kp=300.0, stiff_kd=6.0),
    "hip_roll": MotorCfg(armature=0.025, torque_limit=160.0, stiff_kp=400.0, stiff_kd=8.0),
    "hip_pitch": MotorCfg(armature=0.025, torque_limit=160.0, stiff_kp=400.0, stiff_kd=8.0),
    "knee": MotorCfg(armature=0.035, torque_limit=200.0, stiff_kp=600.0, stiff_kd=10.0),
    "ankle_pitch": MotorCfg(armature=0.012, torque_limit=100.0, stiff_kp=600.0, stiff_kd=8.0),
    "ankle_roll": MotorCfg(armature=0.008, torque_limit=40.0, stiff_kp=120.0, stiff_kd=3.0),
}
"""Drive of each joint class (a leg joint's name without its ``left_`` / ``right_`` prefix)."""
STIFF_ARMATURE = 0.02


def casbot_se_cfg() -> RobotCfg:
    """The CASBOT SE: 46 kg, base 1.1 m above the ground when standing, 6 joints per leg."""
    mirror, sign = mirror_by_name(LEG_JOINTS)
    return RobotCfg(
        name="casbot_se",
        mjcf=ROBOT_XML.relative_to(REPO_ROOT).as_posix(),
        joints=LEG_JOINTS,
        default_joint_pos=DEFAULT_JOINT_POS,
        keyframe="stand",
        base_body=BASE_BODY,
        imu_site="imu",
        foot_sites=FOOT_SITES,
        foot_touch=FOOT_TOUCH,
        collision_touch=COLLISION_TOUCH,
        termination_touch=TERMINATION_TOUCH,
        nominal_mass=46.0,
        base_height_target=1.1,
        motors=motors_by_class(MOTORS),
        stiff_armature=STIFF_ARMATURE,
        mirror_joints=mirror,
        mirror_sign=sign,
    )
