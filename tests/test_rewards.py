"""Reward terms against hand-computed values on constructed states."""

import math
from types import SimpleNamespace

import pytest
import torch

from envs.mdp import rewards as R


def state(**kw):
    n = 2
    base = dict(
        num_envs=n,
        device="cpu",
        base_lin_vel=torch.zeros(n, 3),
        base_ang_vel=torch.zeros(n, 3),
        euler=torch.zeros(n, 3),
        base_height=torch.full((n,), 1.1),
        commands=torch.zeros(n, 3),
        dof_pos=torch.zeros(n, 12),
        default_dof_pos=torch.zeros(12),
        dof_names=("l_hip_yaw", "l_hip_roll", "l_hip_pitch", "l_knee", "l_ankle_pitch", "l_ankle_roll") * 2,
        dof_vel=torch.zeros(n, 12),
        dof_acc=torch.zeros(n, 12),
        torques=torch.zeros(n, 12),
        actions=torch.zeros(n, 12),
        last_actions=torch.zeros(n, 12),
        last_last_actions=torch.zeros(n, 12),
        foot_forces=torch.zeros(n, 2),
        foot_contact=torch.zeros(n, 2, dtype=torch.bool),
        stance_mask=torch.ones(n, 2),
        foot_height=torch.zeros(n, 2),
        swing_target=torch.zeros(n, 2),
        collision_forces=torch.zeros(n, 5),
    )
    base.update(kw)
    return SimpleNamespace(**base)


def test_tracking_lin_vel():
    s = state(
        base_lin_vel=torch.tensor([[1.0, 0.0, 0.0], [0.5, 0.2, 0.1]]), commands=torch.tensor([[1.0, 0, 0], [1.0, 0, 0]])
    )
    r = R.tracking_lin_vel(s, w=5.0)
    assert torch.allclose(r, torch.tensor([1.0, math.exp(-5 * (0.25 + 0.04 + 0.01))]))
    planar = R.tracking_lin_vel(s, w=5.0, planar=True)  # v_z left out
    assert torch.allclose(planar, torch.tensor([1.0, math.exp(-5 * (0.25 + 0.04))]))


def test_tracking_ang_vel_and_mismatch():
    s = state(
        base_ang_vel=torch.tensor([[0.1, 0.2, 0.5], [0, 0, 0]]), commands=torch.tensor([[0, 0, 0.5], [0, 0, 1.0]])
    )
    assert torch.allclose(R.tracking_ang_vel(s, w=5.0), torch.tensor([math.exp(-5 * 0.05), math.exp(-5.0)]))
    # yaw only: world 0 tracks its yaw rate exactly, whatever its roll/pitch rates
    assert torch.allclose(R.tracking_ang_vel(s, w=5.0, yaw_only=True), torch.tensor([1.0, math.exp(-5.0)]))
    s.base_lin_vel = torch.tensor([[0.0, 0.0, 0.3], [0, 0, 0]])
    assert torch.allclose(R.velocity_mismatch(s, w=5.0), torch.tensor([math.exp(-5 * (0.09 + 0.01 + 0.04)), 1.0]))


def test_tracking_ang_vel_filter_scores_the_filtered_yaw_rate():
    """``filter_s > 0``: the yaw error uses ``env.yaw_rate_filtered``; roll/pitch rates stay raw."""
    s = state(
        base_ang_vel=torch.tensor([[0.1, 0.2, 2.0], [0, 0, -1.0]]),
        commands=torch.tensor([[0, 0, 0.5], [0, 0, 0.0]]),
        yaw_rate_filtered=torch.tensor([0.5, 0.2]),
    )
    assert torch.allclose(
        R.tracking_ang_vel(s, w=5.0, yaw_only=True, filter_s=0.25), torch.tensor([1.0, math.exp(-0.2)])
    )
    full = R.tracking_ang_vel(s, w=5.0, filter_s=0.25)
    assert torch.allclose(full, torch.tensor([math.exp(-5 * 0.05), math.exp(-0.2)]))
    raw = R.tracking_ang_vel(s, w=5.0, yaw_only=True)  # off: the raw yaw rate, as before
    assert torch.allclose(raw, torch.tensor([math.exp(-5 * 2.25), math.exp(-5.0)]))


def test_orientation_height_default_pose():
    s = state(euler=torch.tensor([[0.1, -0.2, 3.0], [0, 0, 0]]), base_height=torch.tensor([1.0, 1.1]))
    assert torch.allclose(R.base_orientation(s, w=5.0), torch.tensor([math.exp(-5 * 0.05), 1.0]))
    assert torch.allclose(R.base_height(s, target=1.1, w=100.0), torch.tensor([math.exp(-100 * 0.01), 1.0]))
    s.dof_pos = torch.zeros(2, 12)
    s.dof_pos[0, 3] = 0.5
    assert torch.allclose(R.default_joint_pos(s, w=2.0), torch.tensor([math.exp(-0.5), 1.0]))
    # hip yaw/roll only: the knee (index 3) is free, a hip roll (index 7) counts
    hips = ["hip_yaw", "hip_roll"]
    assert torch.allclose(R.default_joint_pos(s, w=2.0, joints=hips), torch.tensor([1.0, 1.0]))
    s.dof_pos[1, 7] = 0.3
    assert torch.allclose(R.default_joint_pos(s, w=2.0, joints=hips), torch.tensor([1.0, math.exp(-2 * 0.09)]))
    with pytest.raises(ValueError, match="match no joint"):
        R.default_joint_pos(s, joints=["elbow"])


def test_contact_pattern_is_exact_match():
    s = state(
        stance_mask=torch.tensor([[1.0, 0.0], [1.0, 1.0]]),
        foot_contact=torch.tensor([[True, False], [True, False]]),
    )
    assert R.contact_pattern(s).tolist() == [1.0, 0.0]


def test_feet_clearance_counts_swing_feet_only():
    s = state(
        stance_mask=torch.tensor([[1.0, 0.0], [1.0, 1.0]]),
        foot_height=torch.tensor([[0.0, 0.08], [0.3, 0.3]]),
        swing_target=torch.tensor([[0.0, 0.1], [0.0, 0.0]]),
    )
    r = R.feet_clearance(s, w=500.0)
    assert torch.allclose(r, torch.tensor([math.exp(-500 * 0.0004), 0.0]))
    # tracking better pays more (positive weight in the table)
    s.foot_height[0, 1] = 0.1
    assert R.feet_clearance(s, w=500.0)[0] > r[0]


def test_feet_air_time_pays_the_shorter_mode_time_in_single_support_when_moving():
    """In single support the shorter of the two mode times, capped at the threshold; 0 in double
    support, in flight and under a planar command of norm <= min_command (hand computation)."""
    contact = torch.tensor([[True, False], [True, False], [True, True], [False, False], [False, True]])
    mode = torch.tensor([[0.3, 0.1], [0.9, 0.6], [0.5, 0.5], [0.2, 0.2], [0.3, 0.25]])
    cmd = torch.tensor([[0.5, 0, 0], [0, 0.3, 0], [1.0, 0, 0], [1.0, 0, 0], [0.05, 0.05, 1.0]])
    s = state(foot_contact=contact, foot_mode_time=mode, commands=cmd)
    r = R.feet_air_time(s, threshold=0.4, min_command=0.1)
    assert torch.allclose(r, torch.tensor([0.1, 0.4, 0.0, 0.0, 0.0]))  # world 4: |(0.05, 0.05)| < 0.1
    # the gate is strict: a planar command of norm exactly min_command pays nothing, just above it pays
    s.commands = torch.tensor([[0.1, 0, 0], [0, -0.1, 0], [0.11, 0, 0], [0, 0, 0], [0, 0, 0]])
    s.foot_contact = torch.tensor([[True, False]] * 5)
    r = R.feet_air_time(s, threshold=0.4, min_command=0.1)
    assert r.tolist()[:3] == [0.0, 0.0, pytest.approx(0.4)] and r[3:].tolist() == [0.0, 0.0]  # world 2: capped
    assert R.feet_air_time.needs == {"foot_mode_time": None}


def test_mode_time_restarts_at_each_contact_change():
    """``gait.update_mode_time``: +dt while a foot keeps its contact state, dt on the step it changes."""
    from envs.mdp.gait import update_mode_time

    t, last = torch.zeros(1, 2), torch.zeros(1, 2, dtype=torch.bool)
    seq = [[True, True], [True, False], [True, False], [False, False], [False, True]]
    seen = []
    for c in seq:
        update_mode_time(t, last, torch.tensor([c]), 0.02)
        seen += t[0].tolist()
    assert seen == pytest.approx([0.02, 0.02, 0.04, 0.02, 0.06, 0.04, 0.02, 0.06, 0.04, 0.02])
    assert last.tolist() == [[False, True]]


def test_feet_slide_sums_the_planar_speed_of_the_feet_in_contact():
    vel = torch.tensor([[[0.3, 0.4], [1.0, 0.0]], [[0.3, 0.4], [0.0, 2.0]]])  # (N, 2 feet, xy)
    contact = torch.tensor([[True, False], [True, True]])
    s = state(foot_xy_vel=vel, foot_contact=contact)
    assert torch.allclose(R.feet_slide(s), torch.tensor([0.5, 2.5]))
    assert R.feet_slide.needs == {"foot_xy_vel": None}


def test_foot_velocity_is_the_step_difference_and_zero_after_a_reset():
    """``gait.update_foot_velocity``: (xy - last) / dt for tracked worlds, 0 for a world just reset."""
    from envs.mdp.gait import update_foot_velocity

    vel, last = torch.zeros(2, 2, 2), torch.zeros(2, 2, 2)
    tracked = torch.tensor([True, False])
    xy = torch.tensor([[[0.01, 0.0], [0.0, -0.02]], [[5.0, 5.0], [5.0, 5.0]]])
    update_foot_velocity(vel, last, tracked, xy, 0.02)
    assert torch.allclose(vel[0], torch.tensor([[0.5, 0.0], [0.0, -1.0]])) and vel[1].abs().max() == 0
    assert torch.equal(last, xy) and tracked.all()


def test_contact_forces_and_collision():
    s = state(
        foot_forces=torch.tensor([[450.0, 300.0], [700.0, 0.0]]),
        collision_forces=torch.tensor([[0.0, 0.05, 0.2, 0, 0], [1.0, 1.0, 0, 0, 5.0]]),
    )
    assert R.contact_forces(s, threshold=400.0, max_excess=100.0).tolist() == [50.0, 100.0]
    assert R.collision(s, threshold=0.1).tolist() == [1.0, 3.0]


def test_smoothness_acc_torque_power():
    a = torch.zeros(2, 12)
    a[0, 0] = 1.0
    s = state(actions=a, last_actions=torch.zeros(2, 12), last_last_actions=-a)
    # a - 2 a1 + a2 = 1 - 0 - 1 = 0 for env 0
    assert torch.allclose(R.action_smoothness(s), torch.tensor([0.0, 0.0]))
    s.last_actions = a.clone()
    assert torch.allclose(R.action_smoothness(s), torch.tensor([2.0, 0.0]))
    tau = torch.zeros(2, 12)
    tau[0, :2] = torch.tensor([3.0, -4.0])
    qd = torch.zeros(2, 12)
    qd[0, :2] = torch.tensor([2.0, 1.0])
    s.torques, s.dof_vel, s.dof_acc = tau, qd, qd * 10
    assert R.joint_torque(s).tolist() == [25.0, 0.0]
    assert R.joint_power(s).tolist() == [10.0, 0.0]
    assert R.joint_acceleration(s).tolist() == [500.0, 0.0]


def test_reward_signs_in_config():
    from envs.config import RewardsCfg

    terms = RewardsCfg().terms()
    penalties = {
        "contact_forces",
        "collision",
        "action_smoothness",
        "joint_acceleration",
        "joint_torque",
        "joint_power",
    }
    for name, t in terms.items():
        assert (t.weight < 0) == (name in penalties), name
    assert terms["tracking_lin_vel"].weight == 1.4 and terms["feet_clearance"].weight == 1.6


def test_reward_manager_weights_clip_and_episode_means_by_hand():
    """``RewardManager``: weight x dt per active term, the clip at zero of the terms before
    ``after_clip`` ones, the per-term episode sums and their per-second means; the filtered yaw rate's
    time constant comes from the terms that declare they read it (``needs``)."""
    from envs.config import RewardsCfg, RewardTerm
    from envs.mdp.reward_manager import RewardManager

    cfg = RewardsCfg()
    for t in cfg.terms().values():
        t.weight = 0.0
    cfg.tracking_lin_vel = RewardTerm(R.tracking_lin_vel, 2.0, {"w": 4.0, "planar": True})
    cfg.joint_acceleration = RewardTerm(R.joint_acceleration, -1.0, {})
    cfg.termination = RewardTerm(R.termination, -10.0, {}, after_clip=True)
    dt = 0.02
    rm = RewardManager(cfg, state().dof_names, dt, 2, torch.device("cpu"))
    assert rm.active_names == ["tracking_lin_vel", "joint_acceleration", "termination"]
    env = state(dof_acc=torch.tensor([[0.0] * 12, [1.0] * 12]), terminated=torch.tensor([False, True]))
    # world 0: 2.0 dt (perfect tracking, nothing else); world 1: 2.0 dt - 12 dt < 0 -> clipped, then -10 dt
    total = rm.compute(env)
    torch.testing.assert_close(total, torch.tensor([2.0 * dt, -10.0 * dt]))
    assert float(rm.clipped_fraction) == 0.5
    rm.end_episodes(torch.tensor([True, False]), torch.tensor([dt, dt]))
    means = rm.last_episode_means
    torch.testing.assert_close(means["tracking_lin_vel"], torch.tensor([2.0, 0.0]))
    assert float(rm.episode_sums["joint_acceleration"][1]) == pytest.approx(-12.0 * dt)  # still running
    assert rm.yaw_filter_s() == 0.0
    cfg.tracking_ang_vel = RewardTerm(R.tracking_ang_vel, 1.0, {"w": 4.0, "yaw_only": True, "filter_s": 0.25})
    assert RewardManager(cfg, state().dof_names, dt, 2, torch.device("cpu")).yaw_filter_s() == 0.25
