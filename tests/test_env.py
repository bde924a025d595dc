"""Env behaviour on real MuJoCo-Warp physics (CPU, few worlds)."""

import math

import numpy as np
import pytest
import torch

from cfg import paper_teacher_env_cfg, teacher_env_cfg
from envs.locomotion_env import CasbotLocomotionEnv
from envs.mdp.layout import env_layout
from envs.mdp.randomization import lag_physics_steps as dr_lag
from tests.conftest import quiet, small


def _span(layout):
    spans = sorted(layout.values())
    assert spans[0][0] == 0
    for (_, a1), (b0, _) in zip(spans, spans[1:], strict=False):
        assert a1 == b0
    return spans[-1][1]


LAYOUT = env_layout(teacher_env_cfg())  # the CASBOT SE's
PROPRIO_LAYOUT, PRIVILEGED_LAYOUT, AUX_LAYOUT = LAYOUT.proprio, LAYOUT.privileged, LAYOUT.aux


def test_observation_layout_matches_paper_table():
    assert _span(PROPRIO_LAYOUT) == 47
    assert _span(PRIVILEGED_LAYOUT) == 213
    assert _span(AUX_LAYOUT) == 48
    assert PRIVILEGED_LAYOUT["height_map"] == (26, 213)  # 187 points


def test_observation_group_shapes(student_env):
    obs = student_env.get_observations()
    n = student_env.num_envs
    assert obs["policy"].shape == (n, 15 * 47)
    assert obs["privileged"].shape == (n, 3 * 213)
    assert obs["critic"].shape == (n, 3 * 260)
    assert obs["aux"].shape == (n, 48)
    assert obs["disc_state"].shape == (n, 10 * 260)


def test_teacher_env_does_not_emit_student_groups(teacher_env):
    assert set(teacher_env.get_observations().keys()) == {"policy", "privileged", "critic"}


def test_clean_policy_frame_equals_critic_proprio_without_noise_or_lag():
    cfg = quiet(small(teacher_env_cfg(), num_envs=2))
    env = CasbotLocomotionEnv(cfg, "cpu")
    for _ in range(3):
        obs, *_ = env.step(torch.zeros(2, 12))
    last_policy = obs["policy"][:, -47:]
    last_state = obs["critic"][:, -260:]
    assert torch.allclose(last_policy, last_state[:, :47], atol=1e-5)
    # height map of a robot standing on its flat spawn platform: base ~1.1 m above -> ~0 after offset
    hm = last_state[:, 47 + 26 :]
    assert hm.abs().max() < 0.1
    # aux targets carry the base linear velocity at the table's offset
    a, b = PRIVILEGED_LAYOUT["base_lin_vel"]
    assert torch.allclose(last_state[:, 47 + a : 47 + b], env.base_lin_vel * 2.0, atol=1e-5)


def test_policy_noise_has_the_configured_std_in_observation_units():
    cfg = quiet(small(teacher_env_cfg(), num_envs=64))
    cfg.observations.noise.enabled = True
    env = CasbotLocomotionEnv(cfg, "cpu")
    obs, *_ = env.step(torch.zeros(64, 12))
    diff = obs["policy"][:, -47:] - obs["critic"][:, -260:-213]  # no lags: noise is the only difference
    o, nz = cfg.observations, cfg.observations.noise
    expect = {
        "clock": 0.0,
        "command": 0.0,
        "last_actions": 0.0,
        "dof_pos": nz.dof_pos * o.dof_pos_scale,
        "dof_vel": nz.dof_vel * o.dof_vel_scale,
        "base_ang_vel": nz.ang_vel * o.ang_vel_scale,
        "euler": nz.euler,
    }
    for key, std in expect.items():
        a, b = PROPRIO_LAYOUT[key]
        d = diff[:, a:b]
        if std == 0.0:
            assert torch.equal(d, torch.zeros_like(d)), key
        else:
            assert abs(d.std().item() / std - 1.0) < 0.2, (key, d.std().item(), std)
            assert d.mean().abs() < 4 * std / d.numel() ** 0.5, key


def test_stiff_servos_stand_under_pd_alone():
    """Robot sanity with the stiff-servo ablation (control.actuator = "stiff"): at the default pose
    under PD alone, 2 s of standing keeps the base within 5 cm. The derived servos leave balance to
    the policy (their ankles are softer than the body's gravity stiffness), as on a real humanoid."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=2))
    cfg.control.actuator = "stiff"
    cfg.terrain.kind = "flat"
    cfg.terrain.curriculum = False
    env = CasbotLocomotionEnv(cfg, "cpu")
    env.step(torch.zeros(2, 12))
    h0 = env.base_height.clone()
    for _ in range(int(2.0 / env.dt)):
        _, _, dones, _ = env.step(torch.zeros(2, 12))
        assert not dones.any()
    assert (env.base_height - h0).abs().max() < 0.05
    assert (env.base_height - 1.1).abs().max() < 0.05
    assert env.foot_contact.all()


def test_no_nan_over_a_few_hundred_steps_with_random_actions(teacher_env):
    env = teacher_env
    for _ in range(150):
        obs, rew, dones, extras = env.step(torch.randn(env.num_envs, 12) * 0.5)
        for v in obs.values():
            assert torch.isfinite(v).all()
        assert torch.isfinite(rew).all()
    assert "time_outs" in extras and extras["time_outs"].dtype == torch.bool
    assert "/terrain/level" in extras["log"]


def test_action_lag_and_motor_obs_lag_delay_by_sampled_steps():
    cfg = quiet(small(teacher_env_cfg(), num_envs=3))
    cfg.randomization.lag_step_s = cfg.sim.dt  # lags of up to 20 physics steps (buffers sized for them)
    env = CasbotLocomotionEnv(cfg, "cpu")
    env.lags.action_lag[:] = torch.tensor([0, 5, 8])
    acts = [torch.full((3, 12), 0.1 * (i + 1)) for i in range(4)]
    for a in acts:
        env.step(a)
    # ctrl of the last step's substep k: action issued ceil((L - k) / 4) control steps ago
    scale = env.action_scale
    q0 = env.default_dof_pos
    for k in range(4):
        for e, lag in enumerate([0, 5, 8]):
            delay = max(0, math.ceil((lag - k) / 4))
            expect = q0 + scale * acts[3 - delay][e]
            assert torch.allclose(env.sim.ctrl_sub[k, e], expect, atol=1e-6), (k, e)
    # motor observation lag: joint positions delayed by L physics steps
    snaps = []
    env.lags.obs_motor_lag[:] = torch.tensor([0, 3, 9])
    for _ in range(4):
        env.step(torch.zeros(3, 12))
        snaps.extend(env.sim.snap_qpos[:, :, env.leg_qpos_ids].clone().unbind(0))
    got = env.lags.motor_hist.get(env.lags.obs_motor_lag)[:, :12]
    for e, lag in enumerate([0, 3, 9]):
        assert torch.allclose(got[e], snaps[-1 - lag][e], atol=1e-6)


def test_reset_restores_spawn_state():
    cfg = quiet(small(teacher_env_cfg(), num_envs=2))
    env = CasbotLocomotionEnv(cfg, "cpu")
    for _ in range(10):
        env.step(torch.randn(2, 12))
    mask = torch.tensor([True, False])
    before_other = env.sim.qpos[1].clone()
    env._reset(mask, curriculum=False)
    assert env.episode_length_buf[0] == 0
    assert torch.allclose(env.sim.qpos[0, 7:19], env.default_dof_pos)
    assert env.sim.qvel[0].abs().max() == 0
    assert (env.sim.qpos[0, :2] - env.env_origins[0, :2]).abs().max() <= cfg.spawn_xy_range + 1e-6
    assert torch.equal(env.sim.qpos[1], before_other)
    assert env.actions[0].abs().max() == 0


def test_non_finite_actions_and_observations_reset_their_world_and_are_counted():
    """A NaN or inf action must not pass the clamp (the joints would slam to their limits): its
    world acts with zeros, earns nothing and is reset as a fault, counted under
    ``/faults/non_finite_actions``. A world whose observation is not finite (a NaN friction in its
    privileged frame here) is counted under ``/faults/non_finite_obs`` and reset at the next step;
    the policy never sees the NaN."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=3))
    env = CasbotLocomotionEnv(cfg, "cpu")
    env.step(torch.zeros(3, 12))
    actions = torch.zeros(3, 12)
    actions[1, 4] = float("nan")
    actions[2, 0] = float("inf")
    obs, rew, dones, extras = env.step(actions)
    assert dones.tolist() == [False, True, True] and not extras["time_outs"].any()
    assert rew[1] == 0 and rew[2] == 0 and env.episode_length_buf[1:].tolist() == [0, 0]
    assert torch.isfinite(env.actions).all() and torch.isfinite(env.sim.ctrl_sub).all()
    assert env.sim.ctrl_sub[:, 1].sub(env.default_dof_pos).abs().max() < 1e-6  # zeros, not the limit
    log = extras["log"]
    assert float(log["/faults/non_finite_actions"]) == 2 and float(log["/faults/count"]) == 2
    assert float(log["/faults/non_finite_obs"]) == 0
    # a non-finite observation: cleaned for the policy, counted, and its world reset next step
    env.friction[0] = float("nan")
    obs, _, dones, extras = env.step(torch.zeros(3, 12))
    assert not dones.any() and all(torch.isfinite(v).all() for v in obs.values())
    env.friction[0] = 0.6
    _, rew, dones, extras = env.step(torch.zeros(3, 12))
    assert dones.tolist() == [True, False, False] and rew[0] == 0
    assert float(extras["log"]["/faults/non_finite_obs"]) == 1 and float(extras["log"]["/faults/count"]) == 3


def test_nan_in_one_world_is_reset_and_others_untouched():
    cfg = quiet(small(teacher_env_cfg(), num_envs=3))
    env = CasbotLocomotionEnv(cfg, "cpu")
    env.step(torch.zeros(3, 12))
    ref = CasbotLocomotionEnv(cfg, "cpu")  # same seed, same states
    ref.step(torch.zeros(3, 12))
    env.sim.qvel[1, 8] = float("nan")
    sums_before = env._episode_sums[:, 1].clone()  # one valid step
    obs, rew, dones, _ = env.step(torch.zeros(3, 12))
    ref_obs, ref_rew, ref_dones, _ = ref.step(torch.zeros(3, 12))
    assert dones[1] and not dones[0] and not dones[2]
    assert int(env.faults.count) == 1
    for k in obs.keys():
        assert torch.isfinite(obs[k]).all()
    assert torch.allclose(env.sim.qpos[[0, 2]], ref.sim.qpos[[0, 2]], atol=1e-6)
    assert torch.isfinite(env.sim.qpos[1]).all() and env.episode_length_buf[1] == 0
    # the faulted world earns nothing and its garbage state stays out of the per-term logs
    assert rew[1] == 0
    assert torch.allclose(env._last_episode_means[:, 1], sums_before / (2 * env.dt))  # 2 steps, 1 counted


def _move_terrain(env, mask, fell=None):
    """One curriculum move of the worlds in ``mask`` from where the robots stand now."""
    env.terrain_curriculum.update(mask, env.sim.qpos[:, :2], env.commands, fell)


def test_terrain_curriculum_promotes_and_demotes_legged_gym_rule():
    cfg = quiet(small(teacher_env_cfg(), num_envs=3, levels=3))
    cfg.terrain.demotion = "legged_gym"
    env = CasbotLocomotionEnv(cfg, "cpu")
    env.terrain_levels[:] = 1
    env.env_origins.copy_(env.tterrain.origins[env.terrain_levels, env.terrain_cols])
    env.commands[:] = torch.tensor([1.0, 0.0, 0.0])
    # env 0 walked 5 m (> half a block): promote; env 1 stood still with a 1 m/s command: demote;
    # env 2 walked 3 m (between the thresholds: 20 s * 1 m/s * 0.5 = 10 m > 3 m): demote too
    env.sim.qpos[:, 0] = env.env_origins[:, 0] + torch.tensor([5.0, 0.0, 3.0])
    env.commands[2] = torch.tensor([0.2, 0.0, 0.0])  # commanded 2 m -> 3 m walked is enough: stay
    _move_terrain(env, torch.tensor([True, True, True]))
    assert env.terrain_levels.tolist() == [2, 0, 1]
    # past the top level: a random level
    env.terrain_levels[:] = 2
    env.env_origins.copy_(env.tterrain.origins[env.terrain_levels, env.terrain_cols])
    env.sim.qpos[:, 0] = env.env_origins[:, 0] + 5.0
    _move_terrain(env, torch.tensor([True, False, False]))
    assert 0 <= env.terrain_levels[0] < 3 and env.terrain_levels[1:].tolist() == [2, 2]


def _command_curriculum_env():
    """Two worlds, interval 1 s (50 control steps), both episodes just ended: world 0 at its
    time-out with 0.85 of the maximum tracking (> 0.8), world 1 fell after 10 steps and scores 0
    (were it counted, the mean, 0.425 of the maximum, would not widen). Returns
    ``(cfg, env, full, w, means)``: the reset mask, the term's weight (1.4 per second at a perfect
    kernel) and the stored per-second means to edit."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=2, levels=2))
    cfg.commands.curriculum_interval_s = 1.0
    cfg.commands.curriculum_axes = "all"  # every range widens
    env = CasbotLocomotionEnv(cfg, "cpu")
    full = torch.tensor([True, True])
    env.episode_length_buf = torch.tensor([env.max_episode_length, 10])
    w = env.reward_terms["tracking_lin_vel"].weight
    means = env.last_episode_means["tracking_lin_vel"]
    means[:] = torch.tensor([0.85 * w, 0.0])
    return cfg, env, full, w, means


def test_command_curriculum_decides_once_per_window_on_all_its_time_outs():
    """The rule decides once per ``curriculum_interval_s`` (here
    1 s = 50 control steps) on the mean per-second ``tracking_lin_vel`` of every time-out in that
    window, and widens by ``curriculum_step`` when it exceeds ``curriculum_threshold`` x its
    maximum (weight 1.4 /s), never past the limits. Episodes that did not run to the time-out do
    not count. A window whose steps alternate 0.95 and 0.55 of the maximum averages 0.75 and
    does not widen (a rule that widened at the first good step after the interval would widen at
    the first 0.95 step)."""
    cfg, env, full, w, means = _command_curriculum_env()
    for _ in range(49):  # the first window is still open
        env._update_command_curriculum(full)
    assert float(env.cmd_lin_range) == pytest.approx(0.5)
    env._update_command_curriculum(full)  # its 50th step: 50 time-outs at 0.85
    assert float(env.cmd_lin_range) == pytest.approx(0.6) and float(env.cmd_yaw_range) == pytest.approx(0.6)
    assert float(env.command_manager.window_count) == 0.0 and int(env.command_manager.widen_age) == 0  # a new window
    # alternating lucky and poor steps: mean 0.75 < 0.8, no widening however many windows pass
    for i in range(150):
        means[0] = (0.95 if i % 2 == 0 else 0.55) * w
        env._update_command_curriculum(full)
    assert float(env.cmd_lin_range) == pytest.approx(0.6)
    # a window without any time-out does not decide; it stays open until one ends
    means[0] = 0.85 * w
    none = torch.tensor([False, False])
    for _ in range(60):
        env._update_command_curriculum(none)
    assert float(env.cmd_lin_range) == pytest.approx(0.6)
    env._update_command_curriculum(full)
    assert float(env.cmd_lin_range) == pytest.approx(0.7)
    # interval 0: one decision (and widening) per call, up to the limits (1.5 m/s, 1.0 rad/s)
    env.command_manager._widen_every = 0
    for _ in range(12):
        env._update_command_curriculum(full)
    assert float(env.cmd_lin_range) == pytest.approx(1.5) and float(env.cmd_yaw_range) == pytest.approx(1.0)
    cfg.commands.curriculum_interval_s = -1.0
    with pytest.raises(ValueError, match="curriculum_interval_s"):
        CasbotLocomotionEnv(cfg, "cpu")


def test_command_curriculum_sees_the_tracking_of_episodes_that_end_in_a_step():
    """Through ``env.step``: at the time-out the ranges widen by one ``curriculum_step`` exactly
    when the ended episodes' mean planar tracking per second exceeds the threshold x its maximum
    (the curriculum reads the ended episodes' sums before the reset zeroes them)."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=4, levels=2))
    cfg.episode_length_s = 0.3  # 15 control steps
    cfg.commands.curriculum_interval_s = 0.0
    cfg.commands.curriculum_threshold = 0.05  # a standing robot's tracking is above 0.05 of the maximum
    env = CasbotLocomotionEnv(cfg, "cpu")
    actions = torch.zeros(env.num_envs, env.num_actions)
    for _ in range(env.max_episode_length - 1):
        _, _, dones, _ = env.step(actions)
        assert not dones.any()
    assert float(env.cmd_lin_range) == pytest.approx(0.5)
    _, _, dones, extras = env.step(actions)  # the time-out step
    assert dones.all() and extras["time_outs"].all()
    w = env.reward_terms["tracking_lin_vel"].weight
    tracking = env.last_episode_means["tracking_lin_vel"].mean() / w  # share of the maximum, by hand
    assert 0.05 < float(tracking) < 1.0
    # the default recipe's rule widens the forward range alone
    assert float(env.cmd_forward_range) == pytest.approx(0.6)
    assert float(env.cmd_lin_range) == pytest.approx(0.5) and float(env.cmd_yaw_range) == pytest.approx(0.5)


def test_commanded_path_demotion_against_hand_computation():
    """The paper preset's rule: up when out of the block (> 4 m from its centre); down when the robot
    fell, or when it is less than half as far from its spawn point as its integrated commands asked
    for. The default recipe's ``"fell"`` rule demotes the falls alone."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=5, levels=3))
    cfg.terrain.demotion = "commanded_path"
    env = CasbotLocomotionEnv(cfg, "cpu")
    env.terrain_levels[:] = 1
    env.env_origins.copy_(env.tterrain.origins[env.terrain_levels, env.terrain_cols])
    env.spawn_xy.copy_(env.env_origins[:, :2])
    env.cmd_path[:] = torch.tensor([6.0, 0.0])  # every robot was asked to cover 6 m (along x)
    #                 out of the block | 3.5 m >= 3 m | 2 m < 3 m | fell at 3.5 m | fell out of the block
    walked = torch.tensor([5.0, 3.5, 2.0, 3.5, 4.5])
    env.sim.qpos[:, 0] = env.env_origins[:, 0] + walked
    env.sim.qpos[:, 1] = env.env_origins[:, 1]
    fell = torch.tensor([False, False, False, True, True])
    _move_terrain(env, torch.ones(5, dtype=torch.bool), fell)
    assert env.terrain_levels.tolist() == [2, 1, 0, 0, 2]
    env.terrain_levels[:] = 1  # the same episodes under "fell": world 2's short walk keeps its level
    up, down = env.terrain_moves(fell, demotion="fell")
    assert up.tolist() == [True, False, False, False, True] and down.tolist() == [False, False, False, True, False]
    # the comparison is with the commanded displacement, not the last command's speed: the same 2 m
    # with a 3 m commanded path (e.g. a turn, or a resampled command) is enough to stay
    env.terrain_levels[:] = 1
    env.cmd_path[:] = torch.tensor([0.0, 3.0])
    _move_terrain(env, torch.tensor([False, False, True, False, False]))
    assert env.terrain_levels.tolist() == [1, 1, 1, 1, 1]


def test_a_partial_episode_moves_no_level_and_counts_its_means_from_its_start():
    """rsl-rl assigns random initial episode lengths (a new run, every resume). The first episode of
    such a world ends early: it is no verdict on its block (too short to walk out of it, it could
    mostly only demote) and its per-second term means divide by the steps it ran, not by
    ``episode_length_buf``. Its next episode counts."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=3, levels=3))
    env = CasbotLocomotionEnv(cfg, "cpu")
    env.episode_length_buf = torch.tensor([0, 600, 0])  # world 1 starts 600 steps into its episode
    env.terrain_levels[:] = 1
    env.env_origins.copy_(env.tterrain.origins[env.terrain_levels, env.terrain_cols])
    env.sim.qpos[:, 0:2] = env.env_origins[:, :2]  # at the block centres: no promotion
    # per-second means: world 0 ran 50 steps, world 1 ran 10 (from 600), world 2 is not done
    env._episode_length_buf.copy_(torch.tensor([50, 610, 50]))
    sums = torch.tensor([1.0, 1.0, 1.0])
    env._episode_sums[:] = sums
    env._update_episode_logs(torch.tensor([True, True, False]))
    expect = torch.tensor([1.0 / (50 * env.dt), 1.0 / (10 * env.dt), 0.0])
    torch.testing.assert_close(env._last_episode_means[0], expect)
    # all three fell: the full episodes demote, the partial one keeps its level
    everyone = torch.ones(3, dtype=torch.bool)
    env._reset(everyone, curriculum=True, fell=everyone)
    assert env.terrain_levels.tolist() == [0, 1, 0]
    assert env._episode_start.tolist() == [0, 0, 0]
    env.sim.qpos[:, 0:2] = env.env_origins[:, :2]
    env._reset(everyone, curriculum=True, fell=everyone)  # world 1's next episode is a full one
    assert env.terrain_levels.tolist() == [0, 0, 0]


def test_assigning_lengths_mid_episode_restarts_the_term_sums_with_the_count():
    """An assignment after some steps: the sums gathered before it are dropped, so the per-second
    mean at the episode's end is (sum of the steps after the assignment) / (their count * dt)."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=2, levels=2))
    env = CasbotLocomotionEnv(cfg, "cpu")
    env._episode_length_buf.copy_(torch.tensor([40, 40]))
    env._episode_sums[:] = 5.0  # gathered before the assignment
    env.episode_length_buf = torch.tensor([100, 200])
    assert (env._episode_sums == 0).all()
    env._episode_sums[:] = 2.0  # gathered over the next 20 steps
    env._episode_length_buf.copy_(torch.tensor([120, 220]))
    env._update_episode_logs(torch.tensor([True, True]))
    torch.testing.assert_close(env._last_episode_means[0], torch.full((2,), 2.0 / (20 * env.dt)))


def test_commanded_path_integrates_the_commands_along_the_robots_heading():
    """``cmd_path`` after k steps = sum_t dt * R(yaw_t) cmd_xy (hand computation from the recorded
    yaws); a reset starts it at 0 and records the new spawn point (under a rule that reads it)."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=2, levels=2))
    cfg.terrain.demotion = "commanded_path"
    env = CasbotLocomotionEnv(cfg, "cpu")
    cmd = torch.tensor([[0.5, 0.2, 0.0], [-0.3, 0.0, 0.4]])
    env.commands.copy_(cmd)
    expect = torch.zeros(2, 2)
    for _ in range(5):
        env.step(torch.zeros(2, 12))
        yaw = env.euler[:, 2]
        c, s = torch.cos(yaw), torch.sin(yaw)
        expect += env.dt * torch.stack([c * cmd[:, 0] - s * cmd[:, 1], s * cmd[:, 0] + c * cmd[:, 1]], dim=-1)
    assert env.episode_length_buf.tolist() == [5, 5]  # no reset in between
    assert torch.allclose(env.cmd_path, expect, atol=1e-6)
    env._reset(torch.tensor([True, False]), curriculum=False)
    assert env.cmd_path[0].abs().max() == 0 and torch.allclose(env.cmd_path[1], expect[1])
    assert torch.allclose(env.spawn_xy[0], env.sim.qpos[0, :2])


def test_filtered_yaw_rate_is_the_moving_average_of_the_body_yaw_rate():
    """``rewards.tracking_ang_vel.params.filter_s = tau``: after each step ``yaw_rate_filtered`` =
    f + (dt / tau) (omega_z - f) from the recorded yaw rates (hand computation); a reset sets it to 0;
    off (0) it stays 0; a negative value fails at construction."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=2, levels=2))
    cfg.rewards.tracking_ang_vel.params.update(yaw_only=True, filter_s=0.1)
    env = CasbotLocomotionEnv(cfg, "cpu")
    expect = torch.zeros(2)
    actions = 0.5 * torch.randn(6, 2, 12, generator=torch.Generator().manual_seed(0))
    for a in actions:
        env.step(a)
        expect += (env.dt / 0.1) * (env.base_ang_vel[:, 2] - expect)
    assert env.episode_length_buf.tolist() == [6, 6]  # no reset in between
    assert expect.abs().min() > 1e-4 and torch.allclose(env.yaw_rate_filtered, expect, atol=1e-6)
    env._reset(torch.tensor([True, False]), curriculum=False)
    assert env.yaw_rate_filtered[0] == 0 and torch.allclose(env.yaw_rate_filtered[1], expect[1])
    cfg = quiet(small(teacher_env_cfg(), num_envs=2, levels=2))
    assert cfg.rewards.tracking_ang_vel.params["filter_s"] == 0.25  # the default recipe's
    cfg.rewards.tracking_ang_vel.params["filter_s"] = 0.0
    off = CasbotLocomotionEnv(cfg, "cpu")
    off.step(actions[0])
    assert off.yaw_rate_filtered.abs().max() == 0
    cfg.rewards.tracking_ang_vel.params["filter_s"] = -0.1
    with pytest.raises(ValueError, match="filter_s"):
        CasbotLocomotionEnv(cfg, "cpu")


def test_foot_mode_time_is_kept_only_for_the_air_time_term_and_restarts_on_reset():
    """With ``feet_air_time`` on, ``foot_mode_time`` follows the recorded contacts step by step (hand
    computation with ``gait.update_mode_time``'s rule) and a reset sets it to 0; off, it stays 0."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=2, levels=2))
    cfg.rewards.feet_air_time.weight = 0.25
    env = CasbotLocomotionEnv(cfg, "cpu")
    expect, last = torch.zeros(2, 2), torch.zeros(2, 2, dtype=torch.bool)
    actions = 0.5 * torch.randn(8, 2, 12, generator=torch.Generator().manual_seed(1))
    for a in actions:
        env.step(a)
        c = env.foot_contact.clone()
        expect = torch.where(c != last, env.dt, expect + env.dt)
        last = c
    assert env.episode_length_buf.tolist() == [8, 8]  # no reset in between
    assert torch.allclose(env.foot_mode_time, expect, atol=1e-6) and expect.max() > env.dt
    assert "feet_air_time" in env.active_reward_names
    env._reset(torch.tensor([True, False]), curriculum=False)
    assert env.foot_mode_time[0].abs().max() == 0 and torch.allclose(env.foot_mode_time[1], expect[1])
    env.step(actions[0])  # the reset world's first step: every foot starts a mode (dt)
    assert torch.allclose(env.foot_mode_time[0], torch.full((2,), env.dt))
    off = CasbotLocomotionEnv(quiet(small(teacher_env_cfg(), num_envs=2, levels=2)), "cpu")
    off.step(actions[0])
    assert off.foot_mode_time.abs().max() == 0


def test_foot_velocity_is_kept_only_for_the_slide_term_and_zero_after_a_reset():
    """With ``feet_slide`` on, ``foot_xy_vel`` is the step difference of the foot sites' planar
    positions over the control dt (hand computation), 0 on a reset world's next step; off, it stays 0."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=2, levels=2))
    cfg.rewards.feet_slide.weight = -0.5
    env = CasbotLocomotionEnv(cfg, "cpu")
    actions = 0.5 * torch.randn(4, 2, 12, generator=torch.Generator().manual_seed(2))
    env.step(actions[0])
    for a in actions[1:]:
        before = env.sim.site_xpos[:, env.foot_site_ids, :2].clone()
        env.step(a)
        after = env.sim.site_xpos[:, env.foot_site_ids, :2]
        assert torch.allclose(env.foot_xy_vel, (after - before) / env.dt, atol=1e-5)
    assert env.foot_xy_vel.abs().max() > 0 and "feet_slide" in env.active_reward_names
    row = env.reward_breakdown()[env.active_reward_names.index("feet_slide")]  # weight x dt x term
    hand = (env.foot_xy_vel.norm(dim=-1) * env.foot_contact.float()).sum(dim=-1)
    assert torch.allclose(row, -0.5 * env.dt * hand, atol=1e-7)
    env._reset(torch.tensor([True, False]), curriculum=False)
    env.step(actions[0])
    assert env.foot_xy_vel[0].abs().max() == 0 and env.foot_xy_vel[1].abs().max() > 0
    off = CasbotLocomotionEnv(quiet(small(teacher_env_cfg(), num_envs=2, levels=2)), "cpu")
    off.step(actions[0])
    assert off.foot_xy_vel.abs().max() == 0


def test_gait_clock_stops_for_worlds_commanded_to_stand():
    """``gait.still_command``: a world commanded to stand keeps the table's row 0 (both feet in
    stance, no swing target, clock (0, 1)) and ``contact_pattern`` pays it for both feet down; a
    walking world's clock runs; off, the standing world's clock runs too."""
    cmd = torch.tensor([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    envs = {}
    for still in (0.1, 0.0):
        cfg = quiet(small(teacher_env_cfg(), num_envs=2, levels=2))
        cfg.gait.still_command = still
        cfg.rewards.contact_pattern.weight = 0.5
        env = CasbotLocomotionEnv(cfg, "cpu")
        env.commands.copy_(cmd)
        for _ in range(10):  # step 10 is single support (left foot stands) on the running clock
            env.step(torch.zeros(2, 12))
        assert env.episode_length_buf.tolist() == [10, 10] and torch.equal(env.commands, cmd)
        envs[still] = env
    on, off = envs[0.1], envs[0.0]
    table = on._gait_table
    assert table[10, 1:3].tolist() == [1.0, 0.0]
    assert on.stance_mask[0].tolist() == [1.0, 1.0] and on.swing_target[0].abs().max() == 0
    assert on.gait_clock[0].tolist() == [0.0, 1.0] and float(on.phase[0]) == 0.0
    assert torch.equal(on.stance_mask[1], table[10, 1:3]) and torch.equal(on.gait_clock[1], table[10, 5:7])
    assert torch.equal(off.stance_mask[0], table[10, 1:3]) and torch.equal(off.gait_clock[0], table[10, 5:7])
    row = on.reward_breakdown()[on.active_reward_names.index("contact_pattern")]  # weight x dt x term
    both_down = on.foot_contact.all(dim=-1).float()
    assert both_down[0] == 1.0  # a standing robot under zero actions
    assert float(row[0]) == pytest.approx(0.5 * on.dt * float(both_down[0]))
    off_row = off.reward_breakdown()[off.active_reward_names.index("contact_pattern")]
    assert float(off_row[0]) == 0.0  # the running clock asks this standing robot to lift its right foot
    cfg = quiet(small(teacher_env_cfg(), num_envs=2, levels=2))
    cfg.gait.still_command = -0.1
    with pytest.raises(ValueError, match="still_command"):
        CasbotLocomotionEnv(cfg, "cpu")


def test_heading_mode_turns_the_heading_error_into_a_clipped_yaw_rate_command():
    """``heading_command``: yaw-rate command = clip(0.5 * wrap(heading - yaw), +-yaw range), the
    error wrapped through +-pi, recomputed every step from the current pose; resamples draw headings."""
    from envs.mdp.math import euler_xyz_from_quat, quat_from_yaw, yaw_from_quat

    cfg = quiet(small(teacher_env_cfg(), num_envs=4, levels=2))
    cfg.commands.heading_command = True
    cfg.commands.standing_share = cfg.commands.forward_share = 0.0  # every world follows its heading
    env = CasbotLocomotionEnv(cfg, "cpu")
    assert float(env.cmd_yaw_range) == 0.5
    yaw = torch.tensor([0.0, 0.0, math.pi - 0.1, 0.3])
    env.sim.qpos[:, 3:7] = quat_from_yaw(yaw)
    env.heading_target[:] = torch.tensor([0.4, -3.0, -math.pi + 0.1, 0.3])
    env.command_manager.update_heading(yaw_from_quat(env.sim.qpos[:, 3:7]))
    # 0.5 * 0.4 | 0.5 * -3 clipped to -0.5 | wrapped: (-pi + 0.1) - (pi - 0.1) = 0.2 | on heading
    assert torch.allclose(env.commands[:, 2], torch.tensor([0.2, -0.5, 0.1, 0.0]), atol=1e-5)
    env.step(torch.zeros(4, 12))
    now = euler_xyz_from_quat(env.sim.qpos[:, 3:7])[:, 2]
    err = torch.atan2(torch.sin(env.heading_target - now), torch.cos(env.heading_target - now))
    assert torch.allclose(env.commands[:, 2], (0.5 * err).clamp(-0.5, 0.5), atol=1e-5)
    before = env.heading_target.clone()
    env._reset(torch.tensor([True, False, False, False]), curriculum=False)
    assert env.heading_target[0] != before[0] and -math.pi <= env.heading_target[0] <= math.pi
    assert torch.equal(env.heading_target[1:], before[1:])


def test_physics_faults_do_not_move_the_terrain_curriculum():
    """A world reset for a physics fault (non-finite state or |qvel| > limit) keeps its level: its
    displacement is a blow-up, not a walk (it would otherwise be promoted for flying off)."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=2, levels=3))
    env = CasbotLocomotionEnv(cfg, "cpu")
    env.step(torch.zeros(2, 12))
    env.terrain_levels[:] = 1
    env.env_origins.copy_(env.tterrain.origins[env.terrain_levels, env.terrain_cols])
    # both worlds 6 m from their block centre (> half a block); world 0 also blows up
    env.sim.qpos[:, 0] = env.env_origins[:, 0] + 6.0
    env.sim.qvel[0, 6:] = 1e4
    _, _, dones, _ = env.step(torch.zeros(2, 12))
    assert int(env.faults.count) == 1 and dones[0]
    assert int(env.terrain_levels[0]) == 1  # fault: no curriculum move
    if dones[1]:  # world 1 was teleported too; if that ended its episode it is a genuine move
        assert int(env.terrain_levels[1]) == 2


def test_lag_rows_count_milliseconds_rounded_to_physics_steps():
    """The table's lag steps are 1 ms: 5-20 ms of action lag is 1-4 physics steps of 5 ms."""
    assert [dr_lag(k, 0.001, 0.005) for k in (0, 2, 3, 5, 7, 8, 12, 13, 20)] == [0, 0, 1, 1, 1, 2, 2, 3, 4]
    assert dr_lag(torch.tensor([1, 10, 20]), 0.005, 0.005).tolist() == [1, 10, 20]  # one step = dt
    assert dr_lag(torch.tensor([5, 20]), 0.001, 0.002).tolist() == [3, 10]  # 2.5 rounds up
    cfg = small(teacher_env_cfg(), num_envs=64)
    r = cfg.randomization
    assert r.lag_step_s == 0.001 and cfg.sim.dt == 0.005
    env = CasbotLocomotionEnv(cfg, "cpu")
    lags = env.lags
    for lag, (lo, hi) in ((lags.action_lag, (1, 4)), (lags.obs_motor_lag, (1, 4)), (lags.obs_imu_lag, (0, 2))):
        assert int(lag.min()) == lo and int(lag.max()) == hi
    assert set(lags.obs_action_lag.tolist()) <= {0, 1}
    # the history buffers cover the longest lag: the worst case steps without indexing errors
    lags.action_lag[:] = 4
    lags.obs_motor_lag[:] = 4
    lags.obs_imu_lag[:] = 2
    for _ in range(3):
        obs, rew, _, _ = env.step(torch.zeros(64, 12))
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()


def test_domain_randomization_ranges_and_spread():
    cfg = small(teacher_env_cfg(), num_envs=16)
    env = CasbotLocomotionEnv(cfg, "cpu")
    r = cfg.randomization
    f = env.sim.model_fields
    f0 = env.sim.default_model_fields

    def check(x, lo, hi):
        assert x.min() >= lo - 1e-5 and x.max() <= hi + 1e-5, (x.min(), x.max(), lo, hi)
        assert x.std() > 0, "values must differ across worlds"

    check(env.friction, *r.friction)
    check(f["geom_friction"][:, env.contact_geom_ids[0], 0], *r.friction)
    b = env.base_body_id
    check(f["body_mass"][:, b] - f0["body_mass"][:, b], *r.base_mass)
    check(f["body_ipos"][:, b] - f0["body_ipos"][:, b], *r.com_displacement)
    link = f["body_mass"][:, b + 1] / f0["body_mass"][:, b + 1]
    check(link, *r.link_mass)
    kp = f["actuator_gainprm"][..., 0] / f0["actuator_gainprm"][..., 0]
    check(kp, r.stiffness[0] * r.torque[0], r.stiffness[1] * r.torque[1])
    assert torch.allclose(f["actuator_biasprm"][..., 1], -f["actuator_gainprm"][..., 0])
    check(f["dof_armature"][:, env.leg_dof_ids], *r.joint_armature)
    check(
        f["dof_frictionloss"][:, env.leg_dof_ids],
        r.coulomb_friction[0] * r.joint_friction[0],
        r.coulomb_friction[1] * r.joint_friction[1],
    )
    check(env.motor_offset, *r.motor_offset)
    for lag, rng in (
        (env.lags.action_lag, r.action_lag),
        (env.lags.obs_motor_lag, r.obs_motor_lag),
        (env.lags.obs_action_lag, r.obs_action_lag),
        (env.lags.obs_imu_lag, r.obs_imu_lag),
    ):  # the table's steps of r.lag_step_s (1 ms), rounded to physics steps (5 ms)
        check(lag.float(), *(dr_lag(k, r.lag_step_s, cfg.sim.dt) for k in rng))
    zeta = f["geom_solref"][:, env.contact_geom_ids[0], 1]
    check(zeta, 0.28, 1.0)  # restitution 0.4 -> damping ratio 0.28, restitution 0 -> 1
    # restitution_keeps_stiffness: time constant / zeta, so timeconst x dampratio (the spring's time
    # scale) stays the MJCF's on every contact geom; no other geom is written
    g = env.contact_geom_ids
    sr, sr0 = f["geom_solref"], f0["geom_solref"]
    assert torch.allclose(sr[:, g, 0] * sr[:, g, 1], sr0[:, g, 0], rtol=1e-5)
    assert sr[:, g, 0].max() > 2.5 * sr0[:, g, 0].max()
    other = torch.ones(sr.shape[1], dtype=torch.bool)
    other[g] = False
    assert torch.equal(sr[:, other], sr0[:, other])
    # resampled on reset: only the reset world changes
    before = env.friction.clone()
    from envs.mdp import randomization as dr

    mask = torch.zeros(16, dtype=torch.bool)
    mask[3] = True
    dr.sample(env, mask)
    changed = (env.friction != before).nonzero().flatten().tolist()
    assert changed in ([3], [])


def test_pushes_apply_a_base_wrench():
    cfg = small(teacher_env_cfg(), num_envs=4)
    cfg.randomization.push_interval_s = 0.04  # every 2 control steps
    env = CasbotLocomotionEnv(cfg, "cpu")
    env.step(torch.zeros(4, 12))
    env.step(torch.zeros(4, 12))
    w = env.sim.xfrc_applied[:, env.base_body_id]
    assert w.abs().sum() > 0
    assert (w[:, 2] == 0).all()  # horizontal push force only
    f_max = env.total_mass * cfg.randomization.push_vel_xy[1] / cfg.randomization.push_duration_s
    assert (w[:, :2].abs() <= f_max[:, None] + 1e-3).all()
    priv = env.get_observations()["privileged"][:, -213:]
    a, b = PRIVILEGED_LAYOUT["disturbance_force"]
    assert torch.allclose(priv[:, a:b], w[:, :2] * cfg.observations.force_scale, atol=1e-5)


def test_each_env_knows_terrain_type_and_level(teacher_env):
    types = teacher_env.terrain_type_of_envs()
    assert types.shape == (teacher_env.num_envs,)
    assert teacher_env.terrain_levels.shape == (teacher_env.num_envs,)
    assert np.isin(types.numpy(), np.arange(7)).all()


def test_bad_config_values_fail_clearly():
    import pytest

    cfg = small(teacher_env_cfg())
    cfg.observations.groups = ("policy", "nope")
    with pytest.raises(ValueError, match="nope"):
        CasbotLocomotionEnv(cfg, "cpu")
    cfg = paper_teacher_env_cfg()
    cfg.terrain.kind = "lava"
    with pytest.raises(ValueError, match="lava"):
        CasbotLocomotionEnv(cfg, "cpu")
    cfg = small(teacher_env_cfg())
    cfg.randomization.lag_step_s = 0.0
    with pytest.raises(ValueError, match="lag_step_s"):
        CasbotLocomotionEnv(cfg, "cpu")


def test_commands_resample_on_the_timer_and_on_reset_only():
    cfg = quiet(small(teacher_env_cfg(), num_envs=4))
    cfg.commands.standing_share = cfg.commands.forward_share = 0.0  # every redraw is a new uniform command
    env = CasbotLocomotionEnv(cfg, "cpu")
    every = round(env.cfg.commands.resample_time_s / env.dt)
    env.episode_length_buf = torch.tensor([every - 1, 5, every - 1, 7])  # worlds 0, 2 are due next step
    before = env.commands.clone()
    _, _, dones, _ = env.step(torch.zeros(4, 12))
    assert not dones.any()
    changed = (env.commands != before).any(dim=1)
    assert changed.tolist() == [True, False, True, False]
    assert (env.commands[:, 2].abs() <= env.cmd_yaw_range).all()


def test_gait_table_gives_the_gait_functions_of_the_episode_time():
    from envs.mdp import gait

    env = CasbotLocomotionEnv(quiet(small(teacher_env_cfg(), num_envs=5)), "cpu")
    g = env.cfg.gait
    steps = torch.tensor([0, 1, 17, 333, env.max_episode_length])
    env.episode_length_buf = steps
    env._compute_state()
    phase = gait.step_phase(steps, env.dt, g.cycle_time)
    assert torch.equal(env.phase, phase)
    assert abs(phase[2].item() - 17 * 0.02 / 0.8) < 1e-7 and phase[-1] == 0.0  # 1000 steps: 25 cycles
    assert torch.equal(env.stance_mask, gait.stance_mask(phase, g.ds_fraction))
    assert torch.equal(env.swing_target, gait.swing_height_target(phase, g.ds_fraction, g.swing_height))
    assert torch.equal(env.gait_clock, gait.clock(phase))


def test_clipped_reward_fraction_is_logged():
    env = CasbotLocomotionEnv(quiet(small(paper_teacher_env_cfg(), num_envs=4)), "cpu")  # clips at zero
    env.step(torch.zeros(4, 12))
    env.dof_acc[0] = 1e6  # a huge joint-acceleration penalty in world 0 only
    total = env._compute_rewards()
    assert total[0] == 0 and (total[1:] > 0).all()
    assert env._log_dict()["/rew/clipped_fraction"] == pytest.approx(0.25)
    assert env._log_dict()["/rew/clipped_by_contact_forces"] == 0.0
    env.foot_forces[1] = 1000.0  # both feet 100 N above the cap in world 1: -2 x 100 x 0.05 / s
    env._compute_rewards()
    log = env._log_dict()
    assert log["/rew/clipped_fraction"] == pytest.approx(0.5)
    assert log["/rew/clipped_by_contact_forces"] == pytest.approx(0.25)  # world 0 is clipped by dof_acc
    _, _, _, extras = env.step(torch.zeros(4, 12))
    assert extras["log"]["/rew/clipped_fraction"] == 0.0  # nominal standing: nothing clipped
    assert extras["log"]["/rew/clipped_by_contact_forces"] == 0.0


def test_termination_penalty_is_paid_on_falls_after_the_clip():
    cfg = quiet(small(paper_teacher_env_cfg(), num_envs=4))  # the table's recipe clips at zero
    cfg.rewards.termination.weight = -50.0
    env = CasbotLocomotionEnv(cfg, "cpu")
    assert env.reward_terms["termination"].after_clip and "termination" in env.active_reward_names
    env.step(torch.zeros(4, 12))
    assert not env.terminated.any()
    env.terminated[:] = torch.tensor([True, True, False, False])
    env.dof_acc[[0, 2]] = 1e6  # worlds 0 and 2: the other terms sum below zero and clip to 0
    r = env.reward_breakdown()
    k = env.active_reward_names.index("termination")
    before = torch.cat([r[:k], r[k + 1 :]]).sum(0)
    assert (before[[0, 2]] < 0).all() and (before[[1, 3]] > 0).all()
    pen = -50.0 * env.dt
    torch.testing.assert_close(r[k], torch.tensor([pen, pen, 0.0, 0.0]))
    want = before.clamp(min=0.0) + r[k]
    total = env._compute_rewards()
    torch.testing.assert_close(total, want)
    assert total[0] == pytest.approx(pen) and total[2] == 0.0  # the penalty survives the clip
    # a real step where every robot falls (the base is below a 5 m "fall" height): each pays it
    env.cfg.termination.min_base_height = 5.0
    _, rew, dones, extras = env.step(torch.zeros(4, 12))
    assert dones.all() and not extras["time_outs"].any() and env.terminated.all()
    assert (rew < 0).all() and (rew >= pen).all()
    # the cause: a low base only (the robots stand upright, the pelvis touches nothing)
    assert env.termination_causes.tolist() == [[True, False, False]] * 4


def test_reward_breakdown_sums_to_the_step_reward():
    cfg = quiet(small(teacher_env_cfg(), num_envs=4))
    cfg.rewards.only_positive = False
    env = CasbotLocomotionEnv(cfg, "cpu")
    env.step(0.3 * torch.randn(4, 12))
    env.foot_forces[0] = torch.tensor([550.0, 900.0])  # 50 N over the 500 N threshold, and one capped at 350 N
    r = env.reward_breakdown()
    assert r.shape == (len(env.active_reward_names), 4)
    assert "contact_forces" in env.active_reward_names and "collision" in env.active_reward_names
    torch.testing.assert_close(r.sum(0), env._compute_rewards())
    # one row by hand: the contact-force penalty of the recorded foot forces
    cf = env.reward_terms["contact_forces"]
    want = (env.foot_forces - 500.0).clamp(0.0, 350.0).sum(-1) * cf.weight * env.dt
    torch.testing.assert_close(r[env.active_reward_names.index("contact_forces")], want)
    assert float(want[0]) == pytest.approx(400.0 * -0.02 * env.dt)


def test_restitution_keeps_stiffness_bounces_near_the_table_value():
    """A 1 m/s impact (a foot strike) with the solref of restitution e: keeping the nominal
    stiffness bounces within 0.16 of e; the damping ratio alone at the nominal time constant
    bounces at 0.71 for e = 0.4, the table's top value. The drop
    test is ``docs/scripts/restitution_bounce.rebound`` (MuJoCo C)."""
    from envs.mdp.randomization import restitution_solref
    from tests.conftest import load_script

    _bounce = load_script("docs/scripts/restitution_bounce.py").rebound

    tc0 = torch.tensor(0.02)  # MuJoCo's default, the robot MJCF's
    for e in (0.2, 0.4):
        new = [float(x) for x in restitution_solref(torch.tensor(e), tc0, keep_stiffness=True)]
        old = [float(x) for x in restitution_solref(torch.tensor(e), tc0, keep_stiffness=False)]
        assert new[0] * new[1] == pytest.approx(0.02) and old[0] == pytest.approx(0.02)
        e_new, e_old = _bounce(tuple(new), 1.0), _bounce(tuple(old), 1.0)
        assert abs(e_new - e) < 0.16, (e, e_new)
        assert abs(e_new - e) < abs(e_old - e), (e, e_new, e_old)
    assert e_old > 0.65  # the old mapping at e = 0.4, the loop's last
