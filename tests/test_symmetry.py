"""Left-right mirror (``envs.mdp.symmetry``): hand-checked maps, and a mirrored world on real physics
whose observations are the mirror images of the original's."""

from pathlib import Path

import mujoco
import pytest
import torch
from tensordict import TensorDict

from cfg import flat_env_cfg, flat_runner_cfg, student_env_cfg, student_runner_cfg
from envs.locomotion_env import CasbotLocomotionEnv
from envs.mdp import symmetry as S
from envs.mdp.layout import env_layout
from envs.robots import casbot_se as robot
from tests.conftest import quiet, small

LAYOUT = env_layout(flat_env_cfg())  # the CASBOT SE's, the module-level maps' layout
PROPRIO_LAYOUT, PRIVILEGED_LAYOUT, AUX_LAYOUT = LAYOUT.proprio, LAYOUT.privileged, LAYOUT.aux


def _idx(name: str) -> int:
    return robot.LEG_JOINTS.index(name)


def test_joint_mirror_swaps_legs_and_flips_roll_and_yaw():
    q = torch.arange(1.0, 13.0)
    m = S.mirror_actions(q)
    assert m[_idx("left_hip_yaw")] == -q[_idx("right_hip_yaw")]
    assert m[_idx("right_hip_roll")] == -q[_idx("left_hip_roll")]
    assert m[_idx("left_hip_pitch")] == q[_idx("right_hip_pitch")]
    assert m[_idx("right_knee")] == q[_idx("left_knee")]
    assert m[_idx("left_ankle_pitch")] == q[_idx("right_ankle_pitch")]
    assert m[_idx("left_ankle_roll")] == -q[_idx("right_ankle_roll")]
    assert torch.equal(S.mirror_actions(m), q)


def test_proprio_frame_mirror_by_hand():
    x = torch.arange(1.0, 48.0)
    m = S.mirror_group("policy", x)
    c, cmd, w, e = (PROPRIO_LAYOUT[k][0] for k in ("clock", "command", "base_ang_vel", "euler"))
    assert m[c : c + 2].tolist() == [-x[c].item(), -x[c + 1].item()]  # half a gait cycle on
    assert m[cmd : cmd + 3].tolist() == [x[cmd].item(), -x[cmd + 1].item(), -x[cmd + 2].item()]
    assert m[w : w + 3].tolist() == [-x[w].item(), x[w + 1].item(), -x[w + 2].item()]
    assert m[e : e + 3].tolist() == [-x[e].item(), x[e + 1].item(), -x[e + 2].item()]
    # a stack of 15 frames mirrors frame by frame
    stack = torch.randn(3, 15 * 47)
    ms = S.mirror_group("policy", stack).view(3, 15, 47)
    for k in range(15):
        assert torch.equal(ms[:, k], S.mirror_group("policy", stack.view(3, 15, 47)[:, k]))


def test_privileged_and_aux_mirror_by_hand():
    x = torch.arange(1.0, 214.0)
    m = S.mirror_group("privileged", x)
    a, _ = PRIVILEGED_LAYOUT["base_lin_vel"]
    assert m[a : a + 3].tolist() == [x[a].item(), -x[a + 1].item(), x[a + 2].item()]
    for key in ("contact_phase", "gait_phase"):
        a, _ = PRIVILEGED_LAYOUT[key]
        assert m[a : a + 2].tolist() == [x[a + 1].item(), x[a].item()]
    a, _ = PRIVILEGED_LAYOUT["disturbance_force"]
    assert m[a : a + 2].tolist() == [x[a].item(), -x[a + 1].item()]
    a, _ = PRIVILEGED_LAYOUT["disturbance_torque"]  # a pseudo-vector: x and z flip
    assert m[a : a + 3].tolist() == [-x[a].item(), x[a + 1].item(), -x[a + 2].item()]
    for key in ("friction", "body_weight"):
        a, _ = PRIVILEGED_LAYOUT[key]
        assert m[a] == x[a]
    aux = torch.randn(48)
    ma = S.mirror_group("aux", aux)
    a, b = AUX_LAYOUT["dof_pos"]
    assert torch.equal(ma[a:b], S.mirror_actions(aux[a:b]))


def test_height_map_mirror_maps_each_point_to_its_reflection(teacher_env):
    pts = teacher_env.height_points  # (187, 2) in the yaw-aligned base frame
    a, b = PRIVILEGED_LAYOUT["height_map"]
    perm = S.group_mirror("privileged", 213, "cpu")[0][a:b] - a
    reflected = pts[perm]
    assert torch.allclose(reflected[:, 0], pts[:, 0], atol=1e-6)
    assert torch.allclose(reflected[:, 1], -pts[:, 1], atol=1e-6)


def test_augment_appends_the_mirror_images_and_is_an_involution():
    obs = TensorDict(
        {"policy": torch.randn(5, 705), "privileged": torch.randn(5, 639), "critic": torch.randn(5, 780)},
        batch_size=[5],
    )
    act = torch.randn(5, 12)
    o2, a2 = S.mirror_augment(None, obs, act)
    assert o2.batch_size == torch.Size([10]) and a2.shape == (10, 12)
    assert torch.equal(o2["critic"][:5], obs["critic"]) and torch.equal(a2[5:], S.mirror_actions(act))
    back = S.mirror_obs(o2[5:])
    for k in obs.keys():
        assert torch.equal(back[k], obs[k])
    assert S.mirror_augment(None, None, act)[0] is None
    with pytest.raises(ValueError, match="not a stack"):
        S.mirror_group("policy", torch.randn(2, 50))


def test_mirrored_policy_diagnostic_is_the_mirror_image_and_an_involution():
    """``runs.diagnostics.mirrored`` (``--mirrored`` of the rollout diagnostics): at the
    mirror image of an observation it acts as the mirror image of the policy's action, and twice
    mirrored it is the policy again (an asymmetric linear policy, so neither holds by accident).
    ``symmetrized`` (``--symmetrized``) is the mean of the two and its own mirror image."""
    from runs.diagnostics import mirrored, symmetrized

    w = torch.randn(705, 12, generator=torch.Generator().manual_seed(0))
    policy = lambda o: o["policy"] @ w  # noqa: E731
    obs = TensorDict({"policy": torch.randn(4, 705)}, batch_size=[4])
    m = mirrored(policy)
    assert torch.allclose(m(S.mirror_obs(obs)), S.mirror_actions(policy(obs)), atol=1e-5)
    assert torch.allclose(mirrored(m)(obs), policy(obs), atol=1e-5)
    assert not torch.allclose(m(obs), policy(obs), atol=1e-3)
    sym = symmetrized(policy)  # (--symmetrized) its own mirror image
    assert torch.allclose(mirrored(sym)(obs), sym(obs), atol=1e-5)
    assert torch.allclose(sym(obs), 0.5 * (policy(obs) + m(obs)), atol=1e-6)


def _mirror_joint_map(m: mujoco.MjModel) -> tuple[list[int], list[int], list[float], list[int], list[int]]:
    """Hinge joints' qpos/qvel addresses, their mirror partners' and signs (x/z axis: -1, y: +1)."""
    qa, qb, sign, va, vb = [], [], [], [], []
    for j in range(m.njnt):
        if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        side, _, part = name.partition("_")
        other = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, {"left": "right", "right": "left"}[side] + "_" + part)
        axis = m.jnt_axis[j]
        assert (m.jnt_axis[other] == axis).all()
        qa.append(int(m.jnt_qposadr[j]))
        qb.append(int(m.jnt_qposadr[other]))
        va.append(int(m.jnt_dofadr[j]))
        vb.append(int(m.jnt_dofadr[other]))
        sign.append(1.0 if abs(axis[1]) == 1.0 else -1.0)
    return qa, qb, sign, va, vb


@pytest.mark.parametrize("make_cfg", [flat_env_cfg, student_env_cfg], ids=["teacher", "student"])
def test_a_mirrored_world_observes_the_mirror_images_on_real_physics(make_cfg):
    """World 1 starts as the mirror image of world 0 (pose, gait phase half a cycle on, command) and
    gets the mirrored actions: after 20 control steps (every frame of every stack from the run) each
    observation group of world 1 is the mirror image of world 0's (to float32 rounding: the model
    and the maps are exact mirrors). Pushes are off, so the disturbance entries are 0 here; their
    signs are checked by hand above, the height scan's flip against the env's points."""
    cfg = quiet(small(make_cfg(), num_envs=2, levels=1))
    cfg.terrain.kind = "flat"
    cfg.randomization.push_robots = False
    env = CasbotLocomotionEnv(cfg, "cpu")
    s = env.sim
    qa, qb, sign, va, vb = _mirror_joint_map(env.mjm)
    sign_t = torch.tensor(sign)
    qpos, qvel = s.qpos.clone(), s.qvel.clone()
    o0, o1 = env.env_origins[0], env.env_origins[1]
    qpos[1, 0] = o1[0] + (qpos[0, 0] - o0[0])
    qpos[1, 1] = o1[1] - (qpos[0, 1] - o0[1])
    qpos[1, 2] = qpos[0, 2]
    w, x, y, z = qpos[0, 3:7]
    qpos[1, 3:7] = torch.stack([w, -x, y, -z])
    qpos[1, qa] = qpos[0, qb] * sign_t
    qvel[1, 0:3] = qvel[0, 0:3] * torch.tensor([1.0, -1.0, 1.0])
    qvel[1, 3:6] = qvel[0, 3:6] * torch.tensor([-1.0, 1.0, -1.0])
    qvel[1, va] = qvel[0, vb] * sign_t
    s.qpos.copy_(qpos)
    s.qvel.copy_(qvel)
    s.forward()
    half_cycle = round(cfg.gait.cycle_time / 2 / env.dt)
    env.episode_length_buf[1] = env.episode_length_buf[0] + half_cycle
    env.commands[0] = torch.tensor([0.6, 0.3, 0.4])
    env.commands[1] = env.commands[0] * torch.tensor([1.0, -1.0, -1.0])
    env._compute_state()
    gen = torch.Generator().manual_seed(3)
    for _ in range(20):
        a0 = 0.5 * torch.randn(12, generator=gen)
        obs, _, dones, _ = env.step(torch.stack([a0, S.mirror_actions(a0)]))
    assert not dones.any()
    assert abs(env.euler[0, 0]) > 1e-3 and abs(env.base_lin_vel[0, 1]) > 1e-3  # it does move sideways and roll
    assert {"aux", "disc_state"} <= set(obs.keys()) if make_cfg is student_env_cfg else "critic" in obs.keys()
    for k in obs.keys():
        mirrored = S.mirror_group(k, obs[k][0])
        err = (obs[k][1] - mirrored).abs().max()
        assert err < 1e-4, f"group {k}: world 1 differs from the mirror image of world 0 by {err:.2e}"


def test_symmetry_cfg_reaches_ppo_and_is_refused_elsewhere():
    agent = flat_runner_cfg()
    assert "symmetry_cfg" not in agent.to_dict()["algorithm"]  # off: rsl-rl gets no extension
    agent.algorithm.symmetry_cfg.use_data_augmentation = True
    assert agent.to_dict()["algorithm"]["symmetry_cfg"]["data_augmentation_func"] == "envs.mdp.symmetry:mirror_augment"
    agent.algorithm.symmetry_cfg.use_mirror_loss = True
    with pytest.raises(ValueError, match="mirror_loss_coeff"):
        agent.to_dict()
    student = student_runner_cfg()
    student.algorithm.symmetry_cfg.use_mirror_loss = True
    student.algorithm.symmetry_cfg.mirror_loss_coeff = 1.0
    with pytest.raises(ValueError, match="TMPStudent"):
        student.to_dict()


def test_teacher_trains_with_the_mirror_loss_and_the_student_refuses_it(tmp_path, capsys):
    """train.py passes symmetry_cfg to rsl-rl's PPO: the iteration logs the actor's mirror error
    (the loss it minimises); the TMP student's own update would ignore it, so train.py refuses."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    import train

    sym = ["--set", "agent.algorithm.symmetry_cfg.use_mirror_loss=true"]
    sym += ["--set", "agent.algorithm.symmetry_cfg.mirror_loss_coeff=1.0"]
    sym += ["--set", "agent.algorithm.symmetry_cfg.use_data_augmentation=true"]
    args = ["--device", "cpu", "--num_envs", "4", "--terrain_levels", "2", "--log_root", str(tmp_path)]
    rc = train.main(["--task", "casbot_teacher", "--max_iterations", "2", "--run_name", "m"] + sym + args)
    assert rc == 0
    ea = EventAccumulator(str(tmp_path / "casbot_teacher" / "m"))
    ea.Reload()
    loss = [e.value for e in ea.Scalars("Loss/symmetry")]
    assert len(loss) == 2 and all(0.0 < v < 1e3 for v in loss)
    bad_scan = ["--set", "env.observations.height_map_y=[-0.4,0.6,11]"]
    assert train.main(["--task", "casbot_teacher", "--run_name", "b"] + sym + bad_scan + args) == 2
    assert "symmetric in y" in capsys.readouterr().err
    pack = str(Path(__file__).resolve().parents[1] / "resources" / "teachers" / "casbot_teacher")
    assert train.main(["--task", "casbot_student", "--teacher", pack] + sym + args) == 2
    assert "TMPStudent has its own update" in capsys.readouterr().err


def _random_symmetric_actor(obs: TensorDict, seed: int = 0, distribution_cfg: dict | None = None):
    """A ``SymmetricMLPModel`` with random weights and a normaliser with random (asymmetric) statistics."""
    from tmp_rsl.models import SymmetricMLPModel

    torch.manual_seed(seed)
    actor = SymmetricMLPModel(
        obs,
        {"actor": ["policy", "privileged"]},
        "actor",
        12,
        hidden_dims=[64, 32],
        obs_normalization=True,
        distribution_cfg=distribution_cfg or {"class_name": "GaussianDistribution", "init_std": 1.0},
        obs_mirror="envs.mdp.symmetry:mirror_group",
        action_mirror="envs.mdp.symmetry:mirror_actions",
    )
    actor.obs_normalizer.update(torch.randn(256, actor.obs_dim) * 3.0 + torch.randn(actor.obs_dim))
    actor.eval()
    return actor


def test_symmetric_actor_is_its_own_mirror_image_and_loads_an_mlp_checkpoint():
    """``tmp_rsl.models.SymmetricMLPModel`` with the CASBOT SE's mirror: at the mirror image of an
    observation it outputs the mirror image of its action, for any weights and normaliser; its
    output is the mean of a plain ``MLPModel`` with the same state dict and that model's mirror
    image (so an ``MLPModel`` checkpoint loads into it as its symmetrised policy), and the
    stochastic path samples around the same mean."""
    from rsl_rl.models import MLPModel

    obs = TensorDict({"policy": torch.randn(8, 15 * 47), "privileged": torch.randn(8, 3 * 213)}, batch_size=[8])
    actor = _random_symmetric_actor(obs)
    with torch.no_grad():
        a = actor(obs)
        assert torch.allclose(actor(S.mirror_obs(obs)), S.mirror_actions(a), atol=1e-5)
        plain = MLPModel(
            obs, {"actor": ["policy", "privileged"]}, "actor", 12, hidden_dims=[64, 32], obs_normalization=True,
            distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0},
        )  # fmt: skip
        plain.load_state_dict(actor.state_dict())  # the same keys: no mirror buffer is saved
        plain.eval()
        ref = 0.5 * (plain(obs) + S.mirror_actions(plain(S.mirror_obs(obs))))
        assert torch.allclose(a, ref, atol=1e-5)
        assert not torch.allclose(plain(obs), a, atol=1e-3)  # the plain net is not symmetric by itself
        actor(obs, stochastic_output=True)
        assert torch.allclose(actor.output_mean, a, atol=1e-6)
    # the exported module (TorchScript) carries the maps as buffers and gives the same actions
    jit = torch.jit.script(actor.as_jit())
    x = torch.cat([obs["policy"], obs["privileged"]], dim=-1)
    assert torch.allclose(jit(x), a, atol=1e-5)


@pytest.mark.parametrize("std_type", ["scalar", "log"])
def test_tied_std_makes_the_stochastic_policy_symmetric(std_type):
    """``MirrorTiedGaussianDistribution``: each joint samples with the mean of its own learned std and
    its mirror joint's, so with the symmetric mean the log-probability of the mirrored action at the
    mirrored observation is that of the action itself; rsl-rl's free std breaks that, and both load
    the same state dict."""
    obs = TensorDict({"policy": torch.randn(8, 15 * 47), "privileged": torch.randn(8, 3 * 213)}, batch_size=[8])
    tied_cfg = {
        "class_name": "tmp_rsl.models:MirrorTiedGaussianDistribution",
        "init_std": 1.0,
        "std_type": std_type,
        "action_mirror": "envs.mdp.symmetry:mirror_actions",
    }
    tied = _random_symmetric_actor(obs, distribution_cfg=tied_cfg)
    free = _random_symmetric_actor(obs, distribution_cfg={"class_name": "GaussianDistribution", "std_type": std_type})
    learned = torch.linspace(0.2, 0.9, 12)  # no joint has its mirror's value
    key = "distribution.std_param" if std_type == "scalar" else "distribution.log_std_param"
    state = dict(tied.state_dict(), **{key: learned if std_type == "scalar" else learned.log()})
    assert set(state) == set(free.state_dict())  # no extra key: checkpoints load both ways
    tied.load_state_dict(state)
    free.load_state_dict(state)
    perm, _ = S.joint_mirror()
    a = torch.randn(8, 12)
    with torch.no_grad():
        lp = {}
        for name, m in (("tied", tied), ("free", free)):
            m(obs, stochastic_output=True)
            std = m.output_std
            lp[name] = m.distribution.log_prob(a)
            m(S.mirror_obs(obs), stochastic_output=True)
            lp[name + "_m"] = m.distribution.log_prob(S.mirror_actions(a))
            if name == "tied":
                want = 0.5 * (learned + learned[perm])
                torch.testing.assert_close(std, want.expand(8, 12))
                torch.testing.assert_close(m.output_std, std)  # the mirrored batch samples with the same std
    torch.testing.assert_close(lp["tied_m"], lp["tied"], atol=1e-4, rtol=1e-5)
    assert not torch.allclose(lp["free_m"], lp["free"], atol=1e-2)


def test_bench_sym_variant_times_the_symmetric_actor():
    """``bench.py --teacher_variants sym --student_variants sym+graph`` builds the runners with
    ``agent.symmetric_actor`` on, and leaves the default variant plain."""
    from cfg.agents import student_runner_cfg, teacher_runner_cfg
    from runs.benchmark import runner_cfg

    sym = "tmp_rsl.models:SymmetricMLPModel"
    assert runner_cfg(teacher_runner_cfg, "default")["actor"]["class_name"] == "MLPModel"
    assert runner_cfg(teacher_runner_cfg, "sym+bf16")["actor"]["class_name"] == sym
    student = runner_cfg(student_runner_cfg, "sym+graph")
    assert student["actor"]["class_name"] == sym and student["algorithm"]["cuda_graph_update"] is True


def test_signed_permutation_refuses_maps_that_are_no_mirror():
    from tmp_rsl.models import signed_permutation

    perm, sign = signed_permutation(S.mirror_actions(torch.eye(12)), "action")
    p, s = S.joint_mirror()
    assert perm.tolist() == p and sign.tolist() == s
    with pytest.raises(ValueError, match="not a signed permutation"):
        signed_permutation(2.0 * torch.eye(3), "x")
    with pytest.raises(ValueError, match="not its own inverse"):
        signed_permutation(torch.eye(3)[[1, 2, 0]], "x")  # a 3-cycle


def test_symmetric_actor_cfg_wraps_ppo_and_tmp_student_mlp_actors_only():
    from cfg import get_task

    agent = flat_runner_cfg()
    assert agent.to_dict()["actor"]["class_name"] == "MLPModel"  # off by default
    agent.symmetric_actor.enabled = True
    actor = agent.to_dict()["actor"]
    assert actor["class_name"] == "tmp_rsl.models:SymmetricMLPModel"
    assert actor["obs_mirror"] == "envs.mdp.symmetry:mirror_group"
    assert actor["hidden_dims"] == flat_runner_cfg().to_dict()["actor"]["hidden_dims"]
    dist = actor["distribution_cfg"]
    assert dist["class_name"] == "tmp_rsl.models:MirrorTiedGaussianDistribution"
    assert dist["action_mirror"] == "envs.mdp.symmetry:mirror_actions"
    assert dist["std_range"] == flat_runner_cfg().to_dict()["actor"]["distribution_cfg"]["std_range"]
    agent.symmetric_actor.tie_std = False
    assert agent.to_dict()["actor"]["distribution_cfg"]["class_name"] == "GaussianDistribution"
    agent.symmetric_actor.tie_std = True
    agent.actor["distribution_cfg"] = {"class_name": "HeteroscedasticGaussianDistribution"}
    with pytest.raises(ValueError, match="tie_std=false"):
        agent.to_dict()
    student = get_task("casbot_student").agent_cfg()
    student.symmetric_actor.enabled = True
    assert student.to_dict()["actor"]["class_name"] == "tmp_rsl.models:SymmetricMLPModel"
    refused = (("casbot_roa", "ROA"), ("casbot_ts_student", "TSStudent"), ("casbot_ts_teacher", "Encoder"))
    for task, match in refused:
        cfg = get_task(task).agent_cfg()
        cfg.symmetric_actor.enabled = True
        with pytest.raises(ValueError, match=match):
            cfg.to_dict()


def test_teacher_trains_with_a_symmetric_actor_and_its_export_is_symmetric(tmp_path, capsys):
    """``--set agent.symmetric_actor.enabled=true``: train.py trains and resumes the teacher with the
    symmetric actor, play.py rebuilds it from the run's config.json, and the exported TorchScript
    policy is its own mirror image; an env that breaks the mirror's assumptions is refused."""
    import train
    from deploy.export import export
    from runs.loading import load_run

    args = ["--device", "cpu", "--num_envs", "4", "--terrain_levels", "2", "--log_root", str(tmp_path)]
    on = ["--set", "agent.symmetric_actor.enabled=true"]
    assert train.main(["--task", "casbot_teacher", "--max_iterations", "1", "--run_name", "s"] + on + args) == 0
    run = tmp_path / "casbot_teacher" / "s"
    resume = ["--task", "casbot_teacher", "--resume", "--load_run", str(run), "--max_iterations", "1"]
    assert train.main(resume + args) == 0
    env, runner, ckpt, _ = load_run("casbot_teacher", run, device="cpu", num_envs=2)
    assert ckpt.name == "model_1.pt"
    assert type(runner.alg.get_policy()).__name__ == "SymmetricMLPModel"
    assert type(runner.alg.get_policy().distribution).__name__ == "MirrorTiedGaussianDistribution"
    diffs = export(runner, run)
    assert diffs["torchscript_max_abs_diff"] < 1e-4 and diffs["onnx_max_abs_diff"] < 1e-4
    obs = env.get_observations().to("cpu")
    x = torch.cat([obs["policy"], obs["privileged"]], dim=-1)
    xm = torch.cat([S.mirror_group("policy", obs["policy"]), S.mirror_group("privileged", obs["privileged"])], -1)
    policy = torch.jit.load(str(run / "policy.pt"))
    with torch.no_grad():
        assert torch.allclose(policy(xm), S.mirror_actions(policy(x)), atol=1e-4)
    bad_scan = ["--set", "env.observations.height_map_y=[-0.4,0.6,11]", "--run_name", "b"]
    assert train.main(["--task", "casbot_teacher"] + on + bad_scan + args) == 2  # the mirror's assumptions
    assert "agent.symmetric_actor: the mirror needs" in capsys.readouterr().err
    # a (symmetric) student learns from the symmetric teacher: its frozen teacher is the SymmetricMLPModel
    # the run's config names, loaded from its checkpoint, and acts as its own mirror image at the
    # student's states; so does the student's own actor
    student = ["--task", "casbot_student", "--teacher", str(run), "--max_iterations", "1", "--run_name", "st"]
    assert train.main(student + on + args) == 0
    s_run = tmp_path / "casbot_student" / "st"
    s_env, s_runner, _, _ = load_run("casbot_student", s_run, device="cpu", num_envs=2)
    teacher = s_runner.alg.teacher
    assert type(teacher).__name__ == "SymmetricMLPModel" and not teacher.training
    ref = torch.load(ckpt, map_location="cpu", weights_only=False)["actor_state_dict"]
    assert all(torch.equal(v, ref[k]) for k, v in teacher.state_dict().items())
    s_obs = s_env.get_observations().to("cpu")
    m_obs = s_obs.clone()
    for g in ("policy", "privileged"):
        m_obs[g] = S.mirror_group(g, s_obs[g])
    with torch.no_grad():
        assert torch.allclose(teacher(m_obs), S.mirror_actions(teacher(s_obs)), atol=1e-5)
        policy = s_runner.alg.get_policy()
        assert type(policy).__name__ == "SymmetricMLPModel"
        assert type(policy.distribution).__name__ == "MirrorTiedGaussianDistribution"
        assert torch.allclose(policy(m_obs), S.mirror_actions(policy(s_obs)), atol=1e-5)
