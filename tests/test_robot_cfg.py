"""The robot as config (``envs.robots.RobotCfg``): the env, its observation layout, the mirror and a
training iteration for a second robot description, and the checks that refuse a bad one.

The second robot is the CASBOT SE's MJCF rewritten: joints (and every other part) renamed ``l_*`` /
``r_*``, the ankle roll joints removed (10 leg joints instead of 12), a 4 kg lighter base, and its
own drives (other reflected inertias and torque limits, so other gains).
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from cfg import teacher_env_cfg
from cfg.agents import teacher_runner_cfg
from cfg.overrides import jsonable
from cfg.records import env_from_record
from envs.locomotion_env import CasbotLocomotionEnv
from envs.mdp import symmetry as S
from envs.robots import actuators as A
from envs.robots.base import MotorCfg, RobotCfg, mirror_by_name, motors_by_class
from envs.robots.casbot_se import ROBOT_XML
from envs.scene import build_model
from envs.terrain import Terrain, TerrainCfg
from tests.conftest import quiet, small

JOINTS = tuple(f"{s}_{j}" for s in ("l", "r") for j in ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch"))
POSE = (0.0, 0.0, -0.3, 0.6, -0.3) * 2
MOTORS = {
    "hip_yaw": MotorCfg(armature=0.015, torque_limit=60.0),
    "hip_roll": MotorCfg(armature=0.03, torque_limit=120.0),
    "hip_pitch": MotorCfg(armature=0.03, torque_limit=150.0),
    "knee": MotorCfg(armature=0.04, torque_limit=180.0),
    "ankle_pitch": MotorCfg(armature=0.015, torque_limit=80.0),
}


def variant_mjcf(path: Path) -> Path:
    """The CASBOT SE's MJCF with other names, no ankle roll, a lighter base, a keyframe of its own."""
    xml = ROBOT_XML.read_text().replace('"left_', '"l_').replace('"right_', '"r_')
    xml = re.sub(r'\n\s*<(joint|position) name="[lr]_ankle_roll"[^\n]*', "", xml)
    xml = xml.replace('mass="22.0"', 'mass="18.0"')
    legs = " ".join(str(q) for q in POSE)
    key = f'<key name="stand" qpos="0 0 1.1 1 0 0 0 {legs} 0 0 0 0 0 0" ctrl="{legs}"/>'
    xml = re.sub(r"<key .*?/>", key, xml, flags=re.S)
    path.write_text(xml)
    return path


def variant_robot(mjcf: Path) -> RobotCfg:
    mirror, sign = mirror_by_name(JOINTS, ("l_", "r_"))
    return RobotCfg(
        name="variant",
        mjcf=str(mjcf),
        joints=JOINTS,
        default_joint_pos=POSE,
        keyframe="stand",
        base_body="base_link",
        imu_site="imu",
        foot_sites=("l_sole", "r_sole"),
        foot_touch=("l_foot_touch", "r_foot_touch"),
        collision_touch=("pelvis_touch", "l_knee_touch", "r_knee_touch", "l_shin_touch", "r_shin_touch"),
        termination_touch=("pelvis_touch",),
        nominal_mass=42.0,
        base_height_target=1.08,
        motors=motors_by_class(MOTORS, ("l_", "r_")),
        leg_prefixes=("l_", "r_"),
        mirror_joints=mirror,
        mirror_sign=sign,
    )


@pytest.fixture(scope="module")
def robot(tmp_path_factory) -> RobotCfg:
    return variant_robot(variant_mjcf(tmp_path_factory.mktemp("robot") / "variant.xml"))


@pytest.fixture(scope="module")
def env(robot):
    cfg = quiet(small(teacher_env_cfg(), num_envs=2, levels=1))
    cfg.robot = robot
    cfg.terrain.kind = "flat"
    cfg.terrain.curriculum = False
    cfg.observations.groups = ("policy", "privileged", "critic", "aux", "disc_state")
    return CasbotLocomotionEnv(cfg, "cpu")


def test_the_layout_follows_the_robot(env):
    """10 joints: proprio 11 + 30 = 41, privileged 14 + 10 + 187 = 211, aux 12 + 30 = 42."""
    lay = env.layout
    assert (lay.proprio_dim, lay.privileged_dim, lay.aux_dim, lay.state_dim) == (41, 211, 42, 252)
    assert lay.proprio["dof_pos"] == (15, 25) and lay.privileged["height_map"] == (24, 211)
    assert env.num_actions == 10 and env.dof_names == JOINTS
    obs = env.get_observations()
    shapes = {k: tuple(v.shape) for k, v in obs.items()}
    assert shapes == {
        "policy": (2, 15 * 41),
        "privileged": (2, 3 * 211),
        "critic": (2, 3 * 252),
        "aux": (2, 42),
        "disc_state": (2, 10 * 252),
    }
    state = obs["critic"][:, -252:]
    w = 41 + lay.privileged["body_weight"][0]
    assert torch.allclose(state[:, w], torch.ones(2), atol=1e-5)  # 42 kg over the nominal 42 kg
    a, b = lay.proprio["dof_pos"]
    q = env.dof_pos - env.default_dof_pos
    assert torch.allclose(state[:, a:b], q, atol=1e-5)


def test_the_model_carries_the_robots_drives(env, robot):
    t = A.derived_actuators(robot)
    knee = JOINTS.index("l_knee")
    w = 2 * np.pi * 10.0
    assert t.kp[knee] == pytest.approx(0.04 * w * w) and t.torque_limit[knee] == 180.0
    np.testing.assert_allclose(env.mjm.actuator_gainprm[:, 0], t.kp)
    np.testing.assert_allclose(env.mjm.actuator_forcerange[:, 1], t.torque_limit)
    np.testing.assert_allclose(env.action_scale.numpy(), t.action_scale, rtol=1e-6)
    dof = env.leg_dof_ids.numpy()
    np.testing.assert_allclose(env.mjm.dof_armature[dof], t.armature)
    with pytest.raises(ValueError, match="no stiff servo gains"):
        A.actuator_table(robot, "stiff")


def test_it_steps_and_its_mirror_is_its_own(env):
    gen = torch.Generator().manual_seed(0)
    for _ in range(5):
        obs, rew, dones, _ = env.step(0.3 * torch.randn(2, 10, generator=gen))
    assert all(torch.isfinite(v).all() for v in obs.values()) and torch.isfinite(rew).all()
    assert env.torques.shape == (2, 10) and env.foot_forces.shape == (2, 2)
    mirror = S.mirror_of(env)
    a = torch.arange(1.0, 11.0)
    m = mirror.mirror_actions(a)
    assert m[JOINTS.index("l_hip_roll")] == -a[JOINTS.index("r_hip_roll")]
    assert m[JOINTS.index("r_knee")] == a[JOINTS.index("l_knee")]
    o2, a2 = S.mirror_augment(env, obs, torch.zeros(2, 10))
    assert o2.batch_size == torch.Size([4]) and a2.shape == (4, 10)
    back = mirror.mirror_obs(o2[2:])
    assert all(torch.equal(back[k], obs[k]) for k in obs.keys())


def test_its_config_round_trips_through_a_record(env):
    rec = json.loads(json.dumps(jsonable(dataclasses.asdict(env.cfg))))
    assert env_from_record(rec) == env.cfg


def test_its_policy_json_describes_it(env, robot, tmp_path):
    from deploy.spec import layout_from_env, load_spec, write_spec

    layout = layout_from_env(env, ["policy"], 15 * 41)
    assert layout["control"]["joints"] == list(JOINTS) and layout["robot"]["mjcf"] == str(robot.mjcf_path)
    assert layout["robot"]["foot_touch_sensors"] == ["l_foot_touch", "r_foot_touch"]
    frames = layout["observations"]["frames"]
    assert frames["proprio"]["size"] == 41 and frames["privileged"]["size"] == 211
    priv = {c["name"]: c for c in frames["privileged"]["components"]}
    assert priv["body_weight"]["scale"] == pytest.approx(1 / 42.0)
    assert priv["height_map"]["offset"] == pytest.approx(1.08)  # the robot's base height target
    spec = load_spec(write_spec(tmp_path / "policy.json", layout))
    assert spec.num_actions == 10 and spec.describe_inputs() == "policy 15 x 41"


def test_one_ppo_iteration_with_the_mirror_augmentation(env):
    from tmp_rsl.runners import AtomicOnPolicyRunner

    agent = teacher_runner_cfg()
    agent.algorithm.symmetry_cfg.use_data_augmentation = True
    cfg = agent.to_dict()
    cfg["num_steps_per_env"] = 4
    runner = AtomicOnPolicyRunner(env, cfg, log_dir=None, device="cpu")
    before = [p.clone() for p in runner.alg.actor.parameters()]
    runner.learn(1)
    assert any(not torch.equal(a, b) for a, b in zip(before, runner.alg.actor.parameters(), strict=True))


def test_a_description_that_disagrees_with_its_mjcf_is_refused(robot):
    flat = Terrain(TerrainCfg(kind="flat"))
    bad = dataclasses.replace(robot, default_joint_pos=(0.0,) * 10)
    with pytest.raises(ValueError, match="keyframe 'stand' holds the leg joints"):
        build_model(bad, flat)
    order = JOINTS[5:] + JOINTS[:5]
    swapped = dataclasses.replace(robot, joints=order, default_joint_pos=POSE, mirror_joints=JOINTS)
    with pytest.raises(ValueError, match="in action order"):
        build_model(swapped, flat)
    with pytest.raises(ValueError, match="no sensor 'l_toe_touch'"):
        build_model(dataclasses.replace(robot, foot_touch=("l_toe_touch", "r_foot_touch")), flat)
    with pytest.raises(ValueError, match="no motor|exactly one"):
        dataclasses.replace(robot, motors=robot.motors[1:]).validate()
    with pytest.raises(ValueError, match="mirror_joints must pair"):
        dataclasses.replace(robot, mirror_joints=JOINTS[1:] + JOINTS[:1]).validate()
