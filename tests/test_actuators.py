"""The actuator model (cfg.control): derived gains against hand computation, their physics in
MuJoCo, the discrete-time stability margin, and the health scalars that tell a walker from a stomper."""

import math

import mujoco
import numpy as np
import pytest
import torch

from cfg import teacher_env_cfg
from envs.mdp import rewards as R
from envs.mdp.metrics import HEALTH_NAMES, health, masked_quantiles
from envs.robots import actuators as A
from envs.robots import casbot_se as robot
from envs.scene import build_model
from envs.terrain import Terrain, TerrainCfg
from tests.test_rewards import state

CASBOT = robot.casbot_se_cfg()
KNEE = robot.LEG_JOINTS.index("left_knee")


def flat_model(table: A.ActuatorTable) -> mujoco.MjModel:
    return build_model(CASBOT, Terrain(TerrainCfg(kind="flat")), 0.6, table)


def test_derived_gains_follow_the_rule_by_hand():
    t = A.derived_actuators(CASBOT, natural_freq_hz=10.0, damping_ratio=2.0, torque_fraction=0.25)
    w = 2 * math.pi * 10.0
    # knee: reflected inertia 0.035 kg m^2, 200 Nm
    assert t.kp[KNEE] == pytest.approx(0.035 * w * w)  # 138.17 Nm/rad
    assert t.kd[KNEE] == pytest.approx(2 * 2.0 * 0.035 * w)  # 8.80 Nm s/rad
    assert t.action_scale[KNEE] == pytest.approx(0.25 * 200.0 / (0.035 * w * w))  # 0.362 rad
    # every joint: one action unit of position error asks for exactly a quarter of its limit
    np.testing.assert_allclose(t.kp * t.action_scale, 0.25 * t.torque_limit)
    # left and right legs share their drives
    np.testing.assert_array_equal(t.kp[:6], t.kp[6:])
    # the MJCF carries the same servos (rounded), so a native MuJoCo user gets this model too
    m = mujoco.MjModel.from_xml_path(str(robot.ROBOT_XML))
    np.testing.assert_allclose(m.actuator_gainprm[:12, 0], t.kp, rtol=1e-3)
    np.testing.assert_allclose(-m.actuator_biasprm[:12, 2], t.kd, rtol=1e-3)
    np.testing.assert_allclose(m.actuator_forcerange[:12, 1], t.torque_limit)
    with pytest.raises(ValueError, match="control.actuator"):
        A.actuator_table(CASBOT, "soft")


@pytest.mark.parametrize("model", ["derived", "stiff"])
def test_one_action_unit_gives_the_table_torque_in_mujoco(model):
    """At rest at the default pose, q* = q0 + scale x 1 makes each servo push kp x scale (clipped)."""
    t = A.actuator_table(CASBOT, model)
    m = flat_model(t)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("stand").id)
    d.qvel[:] = 0.0
    d.ctrl[:] = np.array(robot.DEFAULT_JOINT_POS) + t.action_scale
    mujoco.mj_forward(m, d)
    dof = [m.jnt_dofadr[m.joint(j).id] for j in robot.LEG_JOINTS]
    np.testing.assert_allclose(m.dof_armature[dof], t.armature)
    expect = np.minimum(t.kp * t.action_scale, t.torque_limit)
    np.testing.assert_allclose(d.actuator_force[:12], expect, rtol=1e-6)
    if model == "derived":
        np.testing.assert_allclose(d.actuator_force[:12], 0.25 * t.torque_limit, rtol=1e-6)
    else:  # the stiff ankle pitch saturates at one unit: 600 x 0.25 = 150 > 100 Nm
        assert d.actuator_force[robot.LEG_JOINTS.index("left_ankle_pitch")] == pytest.approx(100.0)


def test_stability_margin_at_the_randomization_extremes():
    """w dt of each joint's PD loop with kp x 1.2 (stiffness) x 1.2 (torque) and the lightest armature."""
    cfg = teacher_env_cfg()
    r, dt = cfg.randomization, cfg.sim.dt
    kp_scale = r.stiffness[1] * r.torque[1]
    inertia = A.leg_inertia(flat_model(A.derived_actuators(CASBOT)), CASBOT)
    assert inertia.min() > 0
    derived = A.stability_margin(A.derived_actuators(CASBOT), inertia, dt, kp_scale, r.joint_armature[0])
    stiff = A.stability_margin(A.stiff_actuators(CASBOT), inertia, dt, kp_scale, r.joint_armature[0])
    assert derived.max() < 0.4  # far inside the explicit-update bound w dt < 2
    ankle = robot.LEG_JOINTS.index("left_ankle_pitch")
    assert stiff[ankle] > 1.0  # the stiff 600 Nm/rad ankle on a 15 g m^2 foot: within 2x of divergence
    # by hand for the derived ankle pitch: sqrt(1.44 x 47.37 / (I + 0.008)) x 0.005
    expect = math.sqrt(kp_scale * A.derived_actuators(CASBOT).kp[ankle] / (inertia[ankle] + 0.008)) * dt
    assert derived[ankle] == pytest.approx(expect)


def test_env_uses_the_configured_table():
    from envs.locomotion_env import CasbotLocomotionEnv
    from tests.conftest import quiet, small

    cfg = quiet(small(teacher_env_cfg(), num_envs=2))
    cfg.control.actuator = "stiff"
    cfg.control.action_scale = 0.3
    env = CasbotLocomotionEnv(cfg, "cpu")
    t = A.stiff_actuators(CASBOT, 0.3)
    np.testing.assert_allclose(env.mjm.actuator_gainprm[:12, 0], t.kp)
    np.testing.assert_allclose(env.action_scale.numpy(), t.action_scale)
    env.step(torch.ones(2, 12))
    expect = env.default_dof_pos + 0.3  # no lag, no motor offset on the quiet robot
    assert torch.allclose(env.sim.ctrl_sub[-1], expect.expand(2, 12), atol=1e-6)
    log = env.extras["log"]
    assert {f"/health/{k}" for k in HEALTH_NAMES} <= set(log)
    assert log["/health/action_rate"] == pytest.approx(1.0)  # zeros -> ones in one step


def test_masked_quantiles_by_hand():
    x = torch.tensor([5.0, 1.0, 9.0, 3.0, 7.0, 100.0])
    mask = torch.tensor([True, True, True, True, True, False])
    # selected sorted: 1 3 5 7 9 -> index floor(q x 4): q=0.5 -> 5, q=0.9 -> 7 (index 3)
    assert masked_quantiles(x, mask, (0.5, 0.9)).tolist() == [5.0, 7.0]
    assert masked_quantiles(x, torch.zeros(6, dtype=torch.bool), (0.5,)).tolist() == [0.0]


def test_health_scalars_by_hand():
    n = 2
    limit = torch.full((1, 12), 100.0)
    torques = torch.zeros(n, 12)
    torques[0, :3] = 100.0  # 3 of 24 at the limit
    torques[1, 0] = -99.5  # within 1 %
    weight = torch.tensor([400.0, 500.0])
    forces = torch.tensor([[800.0, 0.0], [500.0, 2000.0]])  # 2x, swing, 1x, 4x body weight
    contact = forces > 5.0
    a, a_prev = torch.zeros(n, 12), torch.zeros(n, 12)
    a[0] = 0.5
    cmd = torch.tensor([[1.0, 0.0], [0.1, 0.0]])  # the second robot is standing (below 0.2 m/s)
    v = torch.tensor([[0.8, 0.3], [0.5, 0.0]])
    cmd_yaw = torch.tensor([0.5, -0.1])  # the second robot is not turning (below 0.2 rad/s)
    yaw_rate = torch.tensor([0.2, 0.4])
    values = health(torques, limit, forces, contact, weight, a, a_prev, cmd, v, cmd_yaw, yaw_rate).tolist()
    h = dict(zip(HEALTH_NAMES, values, strict=True))
    assert h["torque_at_limit"] == pytest.approx(4 / 24)
    assert h["foot_force_p50"] == pytest.approx(2.0)  # sorted 1 2 4 -> index floor(0.5 x 2) = 1
    assert h["foot_force_p90"] == pytest.approx(2.0)  # index floor(0.9 x 2) = 1
    assert h["action_rate"] == pytest.approx(0.25)  # 12 x 0.5 over 24 entries
    assert h["speed_ratio"] == pytest.approx(0.8)  # (0.8 x 1 + 0.3 x 0) / 1
    assert h["yaw_ratio"] == pytest.approx(0.4)  # 0.2 x 0.5 / 0.5^2
    assert health(torques, limit, forces, contact, weight, a, a_prev, cmd, v)[-1] == 0.0  # no yaw given
    assert health(torques, limit, forces, contact, weight, a, a_prev, cmd, v, cmd_yaw * 0.1, yaw_rate)[-1] == 0.0


def test_speed_terms_by_hand():
    cmd = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.05, 0.0, 0.0]])
    v = torch.tensor([[0.3, 0.0, 0.0], [1.0, 0.0, 0.0], [-0.2, 0.0, 0.0], [0.0, 0.0, 0.0]])
    env = state(commands=cmd, base_lin_vel=v, base_ang_vel=torch.zeros(4, 3))
    # too slow, in the band, wrong way, standing command
    assert R.low_speed(env).tolist() == pytest.approx([-1.0, 1.2, -2.0, 0.0])
    e = torch.tensor([0.7, 0.0, 1.2, 0.05])  # |e_xy|, e_yaw = 0
    expect = 0.5 * (torch.exp(-10 * e) + 1.0) - 0.2 * e
    assert torch.allclose(R.track_vel_hard(env), expect)
    a = torch.tensor([[1.0] * 12] * 4)
    env = state(actions=a[:2], last_actions=torch.zeros(2, 12), last_last_actions=torch.zeros(2, 12))
    # second difference ||1||_2 = sqrt(12); first difference squared 12; magnitude 12
    assert R.action_smoothness(env).tolist() == pytest.approx([math.sqrt(12)] * 2)
    assert R.action_smoothness(env, first=1.0, magnitude=0.05).tolist() == pytest.approx([math.sqrt(12) + 12 + 0.6] * 2)
