"""Velocity commands and the terrain curriculum (``envs.mdp.commands``, ``envs.mdp.curriculum``):
sampling shares, the forward-axis command curriculum, heading mode, checkpoint state and the
commanded-distance promotion, checked against hand-computed values."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from cfg import teacher_env_cfg
from envs.config import CommandsCfg
from envs.locomotion_env import CasbotLocomotionEnv
from envs.mdp.commands import FORWARD, STANDING, UNIFORM, VelocityCommands
from envs.mdp.curriculum import TerrainCurriculum
from envs.terrain import Terrain, TerrainCfg, TorchTerrain
from tests.conftest import quiet, small

DT = 0.02


def _commands(n: int = 20000, **kw) -> VelocityCommands:
    torch.manual_seed(0)
    return VelocityCommands(CommandsCfg(**kw), n, DT, torch.device("cpu"))


def test_shares_draw_standing_and_straight_ahead_commands():
    """A tenth of the draws stand (all three commands 0), a fifth walk straight ahead (vx in
    [forward_min, forward range], vy = yaw = 0), the rest are uniform in the ranges."""
    vc = _commands(standing_share=0.1, forward_share=0.2, init_lin_vel=0.8)
    vc.resample(torch.ones(vc.num_envs, dtype=torch.bool))
    c, k = vc.commands, vc.kind
    n = vc.num_envs
    sd = math.sqrt(0.1 * 0.9 / n)
    assert abs((k == STANDING).float().mean() - 0.1) < 4 * sd
    assert abs((k == FORWARD).float().mean() - 0.2) < 4 * math.sqrt(0.2 * 0.8 / n)
    assert c[k == STANDING].abs().max() == 0
    fwd = c[k == FORWARD]
    assert fwd[:, 1:].abs().max() == 0 and fwd[:, 0].min() >= 0.3 and fwd[:, 0].max() <= 0.8
    assert abs(fwd[:, 0].mean() - 0.55) < 0.01  # uniform on [0.3, 0.8]
    uni = c[k == UNIFORM]
    assert uni[:, :2].abs().max() <= 0.8 and uni[:, 2].abs().max() <= 0.5
    assert uni[:, 0].min() < -0.7 and uni[:, 0].max() > 0.7  # both signs, up to the range
    # only the masked worlds draw
    before = c.clone()
    mask = torch.zeros(n, dtype=torch.bool)
    mask[:5] = True
    vc.resample(mask)
    assert torch.equal(c[5:], before[5:]) and not torch.equal(c[:5], before[:5])


def test_without_shares_the_draws_are_the_uniform_ones():
    """Shares of 0 draw nothing more: the commands are those of the uniform rule alone."""
    a, b = _commands(100), _commands(100, standing_share=0.0, forward_share=0.0)
    torch.manual_seed(3)
    a.resample(torch.ones(100, dtype=torch.bool))
    torch.manual_seed(3)
    b.resample(torch.ones(100, dtype=torch.bool))
    assert torch.equal(a.commands, b.commands) and (a.kind == UNIFORM).all()


def test_forward_axis_curriculum_widens_the_forward_range_alone():
    """``curriculum_axes="forward"``: a good window widens vx's upper bound by ``curriculum_step``;
    backward, lateral and yaw ranges stay. Sampling then reaches vx up to the forward range and
    keeps vx >= -lin_range, |vy| <= lin_range."""
    vc = _commands(1000, curriculum_axes="forward", curriculum_interval_s=0.0)
    timed_out = torch.ones(1000, dtype=torch.bool)
    good, max_per_s = torch.full((1000,), 1.7), 2.0  # 0.85 of the maximum > 0.8
    for _ in range(5):
        vc.update_curriculum(timed_out, good, max_per_s)
    assert float(vc.forward_range) == pytest.approx(1.0)
    assert float(vc.lin_range) == pytest.approx(0.5) and float(vc.yaw_range) == pytest.approx(0.5)
    vc.update_curriculum(timed_out, torch.full((1000,), 1.5), max_per_s)  # 0.75: no widening
    assert float(vc.forward_range) == pytest.approx(1.0)
    vc.resample(timed_out)
    c = vc.commands
    assert c[:, 0].max() > 0.9 and c[:, 0].max() <= 1.0 and c[:, 0].min() >= -0.5
    assert c[:, 1].abs().max() <= 0.5
    # the "all" rule widens every axis, and lin_range is the forward range itself
    va = _commands(10, curriculum_interval_s=0.0)
    assert va.forward_range is va.lin_range
    va.update_curriculum(torch.ones(10, dtype=torch.bool), torch.full((10,), 1.7), max_per_s)
    assert float(va.lin_range) == pytest.approx(0.6) and float(va.yaw_range) == pytest.approx(0.6)


def test_forward_first_curriculum_widens_the_other_axes_after_the_forward_limit():
    """``curriculum_axes="forward_first"``: good windows widen the forward range alone, 0.5 -> 1.5 in
    ten steps of 0.1, exactly as ``"forward"``; the next good windows widen backward / lateral and
    the yaw rate together (0.5 -> 0.6 -> 0.7) while the forward range stays at its limit; a bad
    window widens nothing; the yaw rate stops at ``yaw_limit`` (1.0)."""
    vc = _commands(100, curriculum_axes="forward_first", curriculum_interval_s=0.0)
    ref = _commands(100, curriculum_axes="forward", curriculum_interval_s=0.0)
    timed_out = torch.ones(100, dtype=torch.bool)
    good, bad, max_per_s = torch.full((100,), 1.7), torch.full((100,), 1.5), 2.0  # 0.85 / 0.75 of the maximum
    for _ in range(10):
        vc.update_curriculum(timed_out, good, max_per_s)
        ref.update_curriculum(timed_out, good, max_per_s)
        assert torch.equal(vc.forward_range, ref.forward_range) and float(vc.lin_range) == 0.5
        assert float(vc.yaw_range) == 0.5
    assert float(vc.forward_range) == pytest.approx(1.5)
    for expect in (0.6, 0.7):
        vc.update_curriculum(timed_out, good, max_per_s)
        assert float(vc.lin_range) == pytest.approx(expect) and float(vc.yaw_range) == pytest.approx(expect)
        assert float(vc.forward_range) == pytest.approx(1.5)
    vc.update_curriculum(timed_out, bad, max_per_s)
    assert float(vc.lin_range) == pytest.approx(0.7) and float(vc.yaw_range) == pytest.approx(0.7)
    for _ in range(10):
        vc.update_curriculum(timed_out, good, max_per_s)
    assert float(vc.lin_range) == pytest.approx(1.5) and float(vc.yaw_range) == pytest.approx(1.0)
    vc.resample(timed_out)
    assert vc.commands[:, 0].min() < -1.2 and vc.commands[:, 1].abs().max() > 1.2  # backward and lateral drawn
    # an initial range above its limit would start the curriculum above its top: refused while it runs
    with pytest.raises(ValueError, match="init_lin_vel .2.0. is above commands.lin_vel_limit"):
        _commands(10, curriculum_axes="forward_first", init_lin_vel=2.0)
    with pytest.raises(ValueError, match="init_yaw .1.2. is above commands.yaw_limit"):
        _commands(10, init_yaw=1.2)
    assert float(_commands(10, curriculum=False, init_lin_vel=2.0).lin_range) == 2.0  # no curriculum: as given


def test_curriculum_stages_open_the_ranges_by_step_count_beside_the_gate():
    """``curriculum_stages``: at step 3 the forward range is at least 1.0 (lin, yaw stay 0.5), at step
    6 forward 1.5, lin 1.0, yaw 0.8; bad windows widen nothing in between, good ones widen on top
    (stage 1 then gate: 1.0 + 0.1); a checkpoint carries the step count, so a resumed run reaches
    the next stage on time; under ``"all"`` the larger of forward and lin holds."""
    stages = ((3, 1.0, 0.5, 0.5), (6, 1.5, 1.0, 0.8))
    vc = _commands(10, curriculum_axes="forward_first", curriculum_interval_s=0.0, curriculum_stages=stages)
    timed_out = torch.ones(10, dtype=torch.bool)
    good, bad, max_per_s = torch.full((10,), 1.7), torch.full((10,), 1.5), 2.0
    seen = []
    for _ in range(3):
        vc.update_curriculum(timed_out, bad, max_per_s)
        seen.append(round(float(vc.forward_range), 4))
    assert seen == [0.5, 0.5, 1.0] and int(vc.steps) == 3
    assert float(vc.lin_range) == 0.5 and float(vc.yaw_range) == 0.5
    vc.update_curriculum(timed_out, good, max_per_s)  # the gate widens past the stage's floor
    assert float(vc.forward_range) == pytest.approx(1.1)
    state = vc.state_dict()
    assert int(state["cmd_steps"]) == 4
    again = _commands(10, curriculum_axes="forward_first", curriculum_interval_s=0.0, curriculum_stages=stages)
    again.load_state_dict(state)
    assert int(again.steps) == 4 and float(again.forward_range) == pytest.approx(1.1)
    for _ in range(2):
        again.update_curriculum(timed_out, bad, max_per_s)
    ranges = [float(again.forward_range), float(again.lin_range), float(again.yaw_range)]
    assert ranges == pytest.approx([1.5, 1.0, 0.8])
    va = _commands(10, curriculum_interval_s=0.0, curriculum_stages=((1, 0.7, 0.9, 0.5),))
    va.update_curriculum(timed_out, bad, max_per_s)
    assert float(va.forward_range) == pytest.approx(0.9) and va.forward_range is va.lin_range
    vb = _commands(10, curriculum_interval_s=0.0)  # no stages: the step count runs, the ranges stay
    vb.update_curriculum(timed_out, bad, max_per_s)
    assert int(vb.steps) == 1 and float(vb.forward_range) == 0.5


@pytest.mark.parametrize(
    ("stages", "message"),
    [
        (((10, 1.0, 0.5, 0.5), (5, 1.5, 0.5, 0.5)), "steps must increase"),
        (((-5, 1.0, 0.5, 0.5),), "steps must be an int >= 0"),
        (((10.5, 1.0, 0.5, 0.5),), "steps must be an int >= 0"),
        (((10, 2.0, 0.5, 0.5),), "forward range 2.0 at 10 steps is outside"),
        (((10, 1.0, 0.5, 1.2),), "yaw range 1.2 at 10 steps is outside"),
        (((10, 1.0, 0.5),), "each stage is"),
    ],
)
def test_bad_curriculum_stages_are_refused(stages, message):
    with pytest.raises(ValueError, match=message):
        _commands(2, curriculum_stages=stages)


def test_a_rollout_of_a_run_with_stages_keeps_its_ranges_and_a_resume_opens_them_at_once(tmp_path):
    """A rollout switches the curriculum off (``runs.loading.rollout_env_cfg``): the recorded stages
    are then ignored and the ranges stay where the rollout starts. A state loaded under stages
    applies the floors its step count reached before the first draw."""
    from cfg import get_task
    from cfg.overrides import jsonable
    from runs.loading import rollout_env_cfg

    cfg = teacher_env_cfg()
    cfg.commands.curriculum_stages = ((3, 1.0, 0.5, 0.5),)
    record = {"env": jsonable(dataclasses.asdict(cfg))}
    rollout = rollout_env_cfg(get_task("casbot_teacher"), tmp_path, record, [], 4, 0, hold_command=True)
    assert rollout.commands.curriculum is False and rollout.commands.curriculum_stages == ((3, 1.0, 0.5, 0.5),)
    vc = VelocityCommands(rollout.commands, 4, DT, torch.device("cpu"))
    vc.update_curriculum(torch.ones(4, dtype=torch.bool), torch.full((4,), 2.0), 2.0)
    assert float(vc.forward_range) == 0.5 and int(vc.steps) == 0
    live = _commands(4, curriculum_axes="forward_first", curriculum_stages=((3, 1.0, 0.5, 0.5),))
    live.load_state_dict({**live.state_dict(), "cmd_steps": torch.tensor(5)})
    assert float(live.forward_range) == pytest.approx(1.0)


def test_curriculum_state_round_trips_and_reads_older_checkpoints():
    vc = _commands(4, curriculum_axes="forward")
    vc.forward_range.fill_(1.2)
    state = vc.state_dict()
    assert float(state["cmd_forward_range"]) == pytest.approx(1.2) and float(state["cmd_lin_range"]) == 0.5
    again = _commands(4, curriculum_axes="forward")
    again.load_state_dict(state)
    assert float(again.forward_range) == pytest.approx(1.2) and float(again.lin_range) == 0.5
    # a checkpoint of the "all" rule has no forward range: its lin range is the forward range
    old = {"cmd_lin_range": torch.tensor(0.9), "cmd_yaw_range": torch.tensor(0.7)}
    again.load_state_dict(old)
    assert float(again.forward_range) == pytest.approx(0.9) and float(again.lin_range) == pytest.approx(0.9)


def test_heading_mode_gives_standing_and_forward_worlds_no_turn():
    vc = _commands(3, heading_command=True, standing_share=0.5, forward_share=0.5)
    vc.kind[:] = torch.tensor([UNIFORM, STANDING, FORWARD])
    vc.heading_target[:] = 0.4
    vc.update_heading(torch.zeros(3))
    assert torch.allclose(vc.commands[:, 2], torch.tensor([0.2, 0.0, 0.0]))  # 0.5 x 0.4 for the uniform one


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("standing_share", 1.5, "standing_share must be in"),
        ("forward_share", 0.95, "standing_share \\+ forward_share"),
        ("curriculum_axes", "sideways", "curriculum_axes must be one of"),
        ("lin_vel_limit", -1.0, "lin_vel_limit must be >= 0"),
        ("resample_time_s", 0.0, "resample_time_s must be > 0"),
    ],
)
def test_commands_cfg_out_of_range_is_refused(field, value, message):
    cfg = CommandsCfg(standing_share=0.1)
    setattr(cfg, field, value)
    with pytest.raises(ValueError, match=message):
        VelocityCommands(cfg, 2, DT, torch.device("cpu"))


def _curriculum(**kw) -> TerrainCurriculum:
    t = TerrainCfg(num_levels=3, num_terrains=2, **kw)
    return TerrainCurriculum(t, TorchTerrain(Terrain(t), torch.device("cpu")), 5, 20.0, 0, torch.device("cpu"))


def test_commanded_promotion_scales_with_the_commanded_path():
    """``promotion="commanded"``: up when the robot did not fall, its commanded path is at least
    ``promotion_min_path`` (2 m) and it walked at least 0.8 of it, or when it left its block.
    Worlds (spawned at their block centres, all walking along x):
    0: path 3 m, walked 2.5 m (>= 2.4): up | 1: path 3 m, walked 2.0 m: stays (>= 1.5, no demotion)
    2: path 3 m, walked 2.5 m but fell: down | 3: path 1 m (< 2 m), walked 1 m: stays
    4: path 6 m, walked 4.5 m: out of the block (> 4 m), up under either rule."""
    tc = _curriculum(promotion="commanded")
    tc.levels[:] = 1
    tc.assign_blocks(torch.ones(5, dtype=torch.bool))
    tc.start_episodes(torch.ones(5, dtype=torch.bool), tc.origins[:, :2])
    tc.cmd_path[:, 0] = torch.tensor([3.0, 3.0, 3.0, 1.0, 6.0])
    walked = torch.tensor([2.5, 2.0, 2.5, 1.0, 4.5])
    xy = tc.origins[:, :2] + torch.stack([walked, torch.zeros(5)], dim=-1)
    fell = torch.tensor([False, False, True, False, False])
    commands = torch.zeros(5, 3)
    up, down = tc.moves(xy, commands, fell)
    assert up.tolist() == [True, False, False, False, True]
    # 2.5 m walked sideways of a 3 m path along x covers none of it: no promotion, and a demotion
    side = tc.origins[:, :2] + torch.tensor([0.0, 2.5])
    up_side, down_side = tc.moves(side, commands, torch.zeros(5, dtype=torch.bool))
    assert not up_side[0] and not down_side[0]  # walked 2.5 m >= half the path: the demotion rule keeps it
    assert down.tolist() == [False, False, True, False, False]
    tc.update(torch.ones(5, dtype=torch.bool), xy, commands, fell)
    assert tc.levels.tolist() == [2, 1, 0, 1, 2]
    # the legged_gym rule promotes only the robot that left its block
    block = _curriculum()
    block.levels[:] = 1
    block.assign_blocks(torch.ones(5, dtype=torch.bool))
    block.start_episodes(torch.ones(5, dtype=torch.bool), block.origins[:, :2])
    block.cmd_path.copy_(tc.cmd_path)
    up, _ = block.moves(block.origins[:, :2] + (xy - tc.origins[:, :2]), commands, fell)
    assert up.tolist() == [False, False, False, False, True]
    with pytest.raises(ValueError, match="terrain.promotion must be one of"):
        _curriculum(promotion="faster")


def test_fell_demotion_demotes_only_falls():
    """``demotion="fell"``: down only where the episode ended in a fall and the robot did not leave
    its block; a time-out stays however little of its path it walked (``commanded_path`` demotes it).
    Worlds at level 1 (spawned at their block centres, paths along x):
    0: walked 4.5 m out of the block, then fell: up | 1: path 3 m, walked 0.5 m, timed out: stays
    2: path 3 m, walked 1 m, fell: down | 3: commanded to stand, did not move: stays
    4: path 3 m, walked 2 m: stays."""
    walked = torch.tensor([4.5, 0.5, 1.0, 0.0, 2.0])
    fell = torch.tensor([True, False, True, False, False])
    verdicts = {}
    for rule in ("fell", "commanded_path"):
        tc = _curriculum(demotion=rule)
        tc.levels[:] = 1
        tc.assign_blocks(torch.ones(5, dtype=torch.bool))
        tc.start_episodes(torch.ones(5, dtype=torch.bool), tc.origins[:, :2])
        tc.cmd_path[:, 0] = torch.tensor([6.0, 3.0, 3.0, 0.0, 3.0])
        xy = tc.origins[:, :2] + torch.stack([walked, torch.zeros(5)], dim=-1)
        commands = torch.zeros(5, 3)
        verdicts[rule] = [m.tolist() for m in tc.moves(xy, commands, fell)]
        other = "fell" if rule == "commanded_path" else "commanded_path"
        verdicts[f"{other} asked of {rule}"] = [m.tolist() for m in tc.moves(xy, commands, fell, demotion=other)]
        if rule == "fell":
            assert not tc.moves(xy, commands)[1].any()  # no falls given: nobody is demoted
            tc.update(torch.ones(5, dtype=torch.bool), xy, commands, fell)
            assert tc.levels.tolist() == [2, 1, 0, 1, 1]
    assert verdicts["fell"] == [[True, False, False, False, False], [False, False, True, False, False]]
    assert verdicts["commanded_path"][1] == [False, True, True, False, False]
    # another rule asked of a curriculum (a diagnostic's what-if) gives that rule's verdict
    assert verdicts["fell asked of commanded_path"] == verdicts["fell"]
    assert verdicts["commanded_path asked of fell"][1] == verdicts["commanded_path"][1]
    with pytest.raises(ValueError, match="demotion must be one of"):
        tc.moves(xy, commands, fell, demotion="never")
    with pytest.raises(ValueError, match="terrain.demotion must be one of"):
        _curriculum(demotion="never")


def test_the_default_recipe_demotes_only_falls_and_tracks_the_filtered_yaw_rate():
    """The teacher task (``cfg.casbot.commanded_walking``) demotes by ``"fell"`` and pays its yaw term
    on the yaw rate's 0.25 s moving average (its reward manager asks the env for it); the paper's
    preset keeps the commanded-path demotion and the raw yaw rate."""
    from cfg import paper_teacher_env_cfg
    from envs.mdp.reward_manager import RewardManager

    default, paper = teacher_env_cfg(), paper_teacher_env_cfg()
    assert default.terrain.demotion == "fell" and paper.terrain.demotion == "commanded_path"
    assert default.rewards.tracking_ang_vel.params == {"w": 2.0, "yaw_only": True, "filter_s": 0.25}
    assert paper.rewards.tracking_ang_vel.params["filter_s"] == 0.0
    dofs = [f"j{i}" for i in range(4)]
    assert RewardManager(default.rewards, dofs, DT, 4, torch.device("cpu")).yaw_filter_s() == 0.25
    assert RewardManager(paper.rewards, dofs, DT, 4, torch.device("cpu")).yaw_filter_s() == 0.0


def test_flat_task_widens_its_commands_without_a_terrain_curriculum():
    """``casbot_teacher_flat`` has no terrain curriculum; its command curriculum still runs."""
    from cfg import flat_env_cfg

    cfg = quiet(small(flat_env_cfg(), num_envs=2))
    assert not cfg.terrain.curriculum and cfg.commands.curriculum
    cfg.episode_length_s = 0.1  # 5 control steps
    cfg.commands.curriculum_interval_s = 0.0
    cfg.commands.curriculum_threshold = 0.0  # any tracking widens
    env = CasbotLocomotionEnv(cfg, "cpu")
    for _ in range(env.max_episode_length):
        env.step(torch.zeros(2, 12))
    assert float(env.cmd_forward_range) == pytest.approx(0.6)


def test_curriculum_term_must_be_a_term_with_a_positive_weight():
    cfg = small(teacher_env_cfg(), num_envs=2)
    cfg.commands.curriculum_term = "tracking_lin_velocity"
    with pytest.raises(ValueError, match="is no reward term"):
        CasbotLocomotionEnv(cfg, "cpu")
    cfg.commands.curriculum_term = "base_height"  # weight 0 in the default recipe
    with pytest.raises(ValueError, match="positive weight"):
        CasbotLocomotionEnv(cfg, "cpu")


def test_default_recipe_env_logs_both_command_ranges():
    """The default task's env draws the command shares and logs the forward range beside the
    lateral one; its commands respect the kinds."""
    env = CasbotLocomotionEnv(quiet(small(teacher_env_cfg(), num_envs=64)), "cpu")
    _, _, _, extras = env.step(torch.zeros(64, 12))
    log = extras["log"]
    assert float(log["/commands/forward_range"]) == 0.5 and float(log["/commands/lin_vel_range"]) == 0.5
    assert float(log["/commands/yaw_range"]) == 0.5
    k = env.command_manager.kind
    assert (k == STANDING).any() and (k == FORWARD).any()
    assert env.commands[k == STANDING].abs().max() == 0 and env.commands[k == FORWARD][:, 1:].abs().max() == 0
    state = env.curriculum_state()
    assert set(state) == {"terrain_levels", "cmd_lin_range", "cmd_forward_range", "cmd_yaw_range", "cmd_steps"}
    assert int(state["cmd_steps"]) == 1


def test_env_opens_the_command_stages_inside_its_step():
    """The env counts its steps in the command curriculum: with a stage at step 2 the forward range
    is the initial 0.5 after one step and 0.8 (logged) after two; the count travels in the curriculum
    state."""
    cfg = quiet(small(teacher_env_cfg(), num_envs=4))
    cfg.commands.curriculum_stages = ((2, 0.8, 0.5, 0.5),)
    env = CasbotLocomotionEnv(cfg, "cpu")
    _, _, _, extras = env.step(torch.zeros(4, 12))
    assert float(extras["log"]["/commands/forward_range"]) == 0.5
    _, _, _, extras = env.step(torch.zeros(4, 12))
    assert float(extras["log"]["/commands/forward_range"]) == pytest.approx(0.8)
    assert int(env.curriculum_state()["cmd_steps"]) == 2


def test_curriculum_oracle_moves_kinematic_trackers_as_computed_by_hand():
    """``docs/scripts/curriculum_oracle.episode``: every draw straight ahead at 0.5 m/s (forward
    share 1, ``forward_min`` = the range) for 20 s is a commanded displacement of 10 m. A tracker at
    full speed ends >= 10 - 0.71 m from its block centre (spawn offset <= 0.5 m per axis): all
    promoted. At 0.3 of the speed it ends within 3 + 0.71 m (< 4 m: not promoted) and walked 3 m of
    the 10 (< half): all demoted under ``commanded_path``, none under the default's ``fell``.
    Standing draws (standing share 1) never move nor demote. Under the ``"commanded"`` promotion
    at 0.85 of the speed (8.5 m, >= 0.8 of the path along it) every robot goes up, also with the
    half block (20 m) out of reach."""
    from tests.conftest import load_script

    oracle = load_script("docs/scripts/curriculum_oracle.py")
    cfg = teacher_env_cfg()
    c = cfg.commands
    c.standing_share, c.forward_share, c.forward_min = 0.0, 1.0, 0.5
    torch.manual_seed(0)
    r = oracle.episode(cfg, 0.5, 1.0, 1.0, 64)
    assert r["up"] == 1.0 and r["down"] == 0.0 and r["path"] == pytest.approx(10.0, rel=1e-3)
    r = oracle.episode(cfg, 0.5, 0.3, 1.0, 64)
    assert r["up"] == 0.0 and r["down"] == 0.0  # the default's "fell" rule: kinematic trackers never fall
    cfg.terrain.demotion = "commanded_path"
    r = oracle.episode(cfg, 0.5, 0.3, 1.0, 64)
    assert r["up"] == 0.0 and r["down"] == 1.0
    cfg.terrain.promotion, cfg.terrain.block_size = "commanded", 40.0
    r = oracle.episode(cfg, 0.5, 0.85, 1.0, 64)
    assert r["up"] == 1.0 and r["down"] == 0.0
    c.standing_share, c.forward_share = 1.0, 0.0
    r = oracle.episode(cfg, 0.5, 1.0, 1.0, 64)
    assert r["up"] == 0.0 and r["down"] == 0.0 and r["path"] == 0.0
    # uniform draws with no backward, lateral or yaw range: vx uniform in [0, 0.5] half the time
    # (0 the other half), zeroed below 0.1 m/s, for two 10 s windows along one heading: the mean
    # commanded displacement is 2 x 10 s x 0.5 x (0.5^2 - 0.1^2) / (2 x 0.5) m/s = 2.4 m
    c.standing_share = 0.0
    torch.manual_seed(0)
    r = oracle.episode(cfg, 0.5, 1.0, 1.0, 20000, lateral=0.0, yaw=0.0)
    assert r["path"] == pytest.approx(2.4, rel=0.03)
    c.curriculum_axes = "all"  # one range for every axis: another lateral range is refused
    with pytest.raises(ValueError, match="is the forward range"):
        oracle.episode(cfg, 0.5, 1.0, 1.0, 8, lateral=0.0)
