"""Training end to end on CPU: stock rsl-rl PPO, train.py, TMPStudent, teacher errors, export."""

from __future__ import annotations

import json

import pytest
import torch
import torch.nn.functional as F

import train
from cfg import teacher_env_cfg
from cfg.agents import teacher_runner_cfg
from envs.locomotion_env import CasbotLocomotionEnv
from runs.make import env_dims
from runs.training import build
from tests.conftest import small
from tmp_rsl.modules import AuxHead, Discriminator

ARGS = ["--device", "cpu", "--num_envs", "4", "--terrain_levels", "2"]


def test_stock_on_policy_runner_trains_unchanged(tmp_path):
    from rsl_rl.runners import OnPolicyRunner

    env = CasbotLocomotionEnv(small(teacher_env_cfg()), "cpu")
    cfg = teacher_runner_cfg().to_dict()
    cfg["num_steps_per_env"] = 4
    runner = OnPolicyRunner(env, cfg, log_dir=str(tmp_path), device="cpu")
    before = [p.clone() for p in runner.alg.actor.parameters()]
    runner.learn(1)
    assert any(not torch.equal(a, b) for a, b in zip(before, runner.alg.actor.parameters(), strict=True))


@pytest.fixture(scope="module")
def teacher_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("logs")
    rc = train.main(
        ["--task", "casbot_teacher", "--max_iterations", "2", "--run_name", "t", "--log_root", str(root)] + ARGS
    )
    assert rc == 0
    return root, root / "casbot_teacher" / "t"


def test_teacher_training_writes_run_and_resumes(teacher_run):
    root, run = teacher_run
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["obs_dims"] == {"policy": 705, "privileged": 639, "critic": 780}
    assert cfg["agent"]["actor"]["hidden_dims"] == [1440, 768, 512, 256, 128, 64]
    ckpts = sorted(run.glob("model_*.pt"))
    assert [c.name for c in ckpts] == ["model_0.pt", "model_1.pt"]
    assert list(run.glob("events.out.tfevents*"))
    a0 = torch.load(ckpts[0], weights_only=False)["actor_state_dict"]
    a1 = torch.load(ckpts[1], weights_only=False)["actor_state_dict"]
    assert any(not torch.equal(a0[k], a1[k]) for k in a0)  # parameters changed
    # resume continues the iteration count in the same run
    rc = train.main(
        ["--task", "casbot_teacher", "--resume", "--load_run", "t", "--max_iterations", "1", "--log_root", str(root)]
        + ARGS
    )
    assert rc == 0
    assert (run / "model_2.pt").is_file()
    assert torch.load(run / "model_2.pt", weights_only=False)["iter"] == 2


def test_resume_keeps_the_runs_env_count_and_terrain_levels(teacher_run, tmp_path):
    """A resume without --num_envs / --terrain_levels builds the env the run recorded, not the CPU
    defaults (8 envs, 2 levels); given again, the flags win and config.json records them."""
    import shutil

    _, run = teacher_run
    copy = tmp_path / "casbot_teacher" / "r"
    shutil.copytree(run, copy)
    cfg = json.loads((copy / "config.json").read_text())
    cfg["env"]["num_envs"], cfg["env"]["terrain"]["num_levels"] = 3, 4  # as if trained on 3 envs, 4 levels
    (copy / "config.json").write_text(json.dumps(cfg))
    resume = ["--task", "casbot_teacher", "--resume", "--load_run", "r", "--log_root", str(tmp_path), "--device", "cpu"]
    runner, _, _ = build(train.parse_args(resume))
    env = runner.env
    assert env.num_envs == 3 and env.cfg.terrain.num_levels == 4
    assert int(env.terrain_levels.max()) <= 3 and env.tterrain.origins.shape[:2] == (4, env.cfg.terrain.num_terrains)
    assert json.loads((copy / "config.json").read_text())["env"]["num_envs"] == 3  # unchanged: not rewritten
    runner, _, _ = build(train.parse_args(resume + ["--num_envs", "2", "--terrain_levels", "2"]))
    assert runner.env.num_envs == 2 and runner.env.cfg.terrain.num_levels == 2
    rec = json.loads((copy / "config.json").read_text())["env"]
    assert (rec["num_envs"], rec["terrain"]["num_levels"]) == (2, 2)  # the next resume keeps the new size
    assert train.main(resume + ["--terrain_levels", "0"]) == 2


def test_checkpoints_log_the_policy_weight_rms(teacher_run):
    """Each checkpoint also logs ``Policy/weight_rms/<layer>`` = sqrt(mean(W^2)) of the actor's
    linear layers, equal to the checkpoint's own weights."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    _, run = teacher_run
    ea = EventAccumulator(str(run))
    ea.Reload()
    tags = [t for t in ea.Tags()["scalars"] if t.startswith("Policy/weight_rms/")]
    assert "Policy/weight_rms/mlp.0" in tags and len(tags) == 7  # 6 hidden layers + output
    ckpt = torch.load(run / "model_1.pt", weights_only=False)
    w = ckpt["actor_state_dict"]["mlp.0.weight"]
    logged = {e.step: e.value for e in ea.Scalars("Policy/weight_rms/mlp.0")}
    assert logged[1] == pytest.approx(float(w.square().mean().sqrt()), rel=1e-6)


def test_init_from_a_packed_actor_with_critic_warmup(tmp_path, capsys):
    """A new run from the shipped (actor-only, float16) teacher: the critic-only warm-up iteration
    leaves the actor exactly at the pack's weights; the next iteration trains it."""
    from pathlib import Path

    pack = Path(__file__).resolve().parents[1] / "resources" / "teachers" / "casbot_teacher"
    rc = train.main(
        ["--task", "casbot_teacher", "--init_from", str(pack), "--critic_warmup", "1", "--max_iterations", "2"]
        + ["--run_name", "w", "--log_root", str(tmp_path)]
        + ARGS
    )
    assert rc == 0
    assert "critic warm-up: 1 iterations" in capsys.readouterr().out
    src = torch.load(next(pack.glob("model_*.pt")), weights_only=False)["actor_state_dict"]
    run = tmp_path / "casbot_teacher" / "w"
    a0 = torch.load(run / "model_0.pt", weights_only=False)
    a1 = torch.load(run / "model_1.pt", weights_only=False)
    assert a0["iter"] == 0 and a1["iter"] == 1
    for k, v in src.items():
        if "normalizer" not in k:  # the normaliser keeps collecting statistics during the warm-up
            assert torch.equal(a0["actor_state_dict"][k], v.float()), k
    assert any(not torch.equal(a1["actor_state_dict"][k], v.float()) for k, v in src.items())
    # bad inputs
    assert train.main(["--task", "casbot_teacher", "--init_from", str(tmp_path / "nope")] + ARGS) == 2
    assert "no such run folder" in capsys.readouterr().err
    assert train.main(["--task", "casbot_teacher", "--critic_warmup", "-1"] + ARGS) == 2
    assert "--critic_warmup must be >= 0" in capsys.readouterr().err


def test_unknown_task_and_bad_values_fail_clearly(capsys, tmp_path):
    assert train.main(["--task", "nope", "--log_root", str(tmp_path)]) == 2
    assert "unknown task 'nope'" in capsys.readouterr().err
    assert (
        train.main(["--task", "casbot_teacher", "--num_envs", "0", "--log_root", str(tmp_path), "--device", "cpu"]) == 2
    )
    assert "--num_envs" in capsys.readouterr().err
    assert train.main(["--task", "casbot_teacher", "--cuda_graph_update"] + ARGS + ["--log_root", str(tmp_path)]) == 2
    assert "applies to the TMP student" in capsys.readouterr().err
    assert train.main(["--task", "casbot_ts_student", "--mixed_precision"] + ARGS + ["--log_root", str(tmp_path)]) == 2
    assert "applies to PPO-family updates" in capsys.readouterr().err


def test_bad_teacher_inputs_fail_clearly(capsys, teacher_run, tmp_path):
    root, run = teacher_run
    base = ["--task", "casbot_student", "--log_root", str(root), "--max_iterations", "1"] + ARGS
    assert train.main(base) == 2
    assert "needs --teacher" in capsys.readouterr().err
    assert train.main(base + ["--teacher", "missing_run"]) == 2
    assert "not found" in capsys.readouterr().err
    assert train.main(base + ["--teacher", "t", "--teacher_checkpoint", "model_99.pt"]) == 2
    assert "model_99.pt" in capsys.readouterr().err
    bad = tmp_path / "corrupt"
    bad.mkdir()
    (bad / "config.json").write_text((run / "config.json").read_text())
    (bad / "model_0.pt").write_bytes(b"not a checkpoint")
    assert train.main(base + ["--teacher", str(bad)]) == 2
    assert "cannot be read" in capsys.readouterr().err
    mism = tmp_path / "mismatch"
    mism.mkdir()
    cfg = json.loads((run / "config.json").read_text())
    cfg["obs_dims"]["privileged"] = 100
    (mism / "config.json").write_text(json.dumps(cfg))
    (mism / "model_0.pt").write_bytes((run / "model_0.pt").read_bytes())
    assert train.main(base + ["--teacher", str(mism)]) == 2
    assert "privileged" in capsys.readouterr().err


def test_student_end_to_end_and_export(teacher_run, capsys):
    import play

    root, t_run = teacher_run
    rc = train.main(
        [
            "--task",
            "casbot_student",
            "--teacher",
            "t",
            "--max_iterations",
            "2",
            "--run_name",
            "s",
            "--log_root",
            str(root),
            "--cuda_graph_update",  # ignored off CUDA; recorded in the run's config
            "--mixed_precision",  # bfloat16 autocast (CPU too)
        ]
        + ARGS
    )
    assert rc == 0
    run = root / "casbot_student" / "s"
    alg_cfg = json.loads((run / "config.json").read_text())["agent"]["algorithm"]
    assert alg_cfg["cuda_graph_update"] is True and alg_cfg["use_mixed_precision"] is True
    c0 = torch.load(run / "model_0.pt", weights_only=False)
    c1 = torch.load(run / "model_1.pt", weights_only=False)
    for key in ("actor_state_dict", "discriminator_state_dict", "aux_head_state_dict"):
        assert any(not torch.equal(c0[key][k], c1[key][k]) for k in c0[key] if c0[key][k].is_floating_point()), key
    assert c1["infos"]["teacher_checkpoint"].endswith("model_2.pt") or "model_" in c1["infos"]["teacher_checkpoint"]
    # the student resumes too (teacher given again, discriminator and aux head restored)
    assert (
        train.main(
            [
                "--task",
                "casbot_student",
                "--teacher",
                "t",
                "--resume",
                "--load_run",
                "s",
                "--max_iterations",
                "1",
                "--log_root",
                str(root),
            ]
            + ARGS
        )
        == 0
    )
    c2 = torch.load(run / "model_2.pt", weights_only=False)
    assert c2["iter"] == 2 and "discriminator_state_dict" in c2
    # a resume keeps the run's --cuda_graph_update / --mixed_precision unless given again (--no-...)
    resume = ["--task", "casbot_student", "--teacher", "t", "--resume", "--load_run", "s", "--log_root", str(root)]
    runner, _, _ = build(train.parse_args(resume + ARGS))
    assert runner.alg.cuda_graph_update is True and runner.alg.use_mixed_precision is True
    runner, _, _ = build(train.parse_args(resume + ARGS + ["--no-mixed_precision"]))
    assert runner.alg.cuda_graph_update is True and runner.alg.use_mixed_precision is False
    del runner
    # export round trip
    assert (
        play.main(
            ["--task", "casbot_student", "--load_run", "s", "--export", "--log_root", str(root), "--device", "cpu"]
        )
        == 0
    )
    out = capsys.readouterr().out
    diffs = json.loads(out.strip().splitlines()[-1])
    assert diffs["torchscript_max_abs_diff"] < 1e-5 and diffs["onnx_max_abs_diff"] < 1e-4
    assert (run / "policy.pt").is_file() and (run / "policy.onnx").is_file()
    # policy.json records the command ranges of the exported checkpoint's curriculum
    last = max(run.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    state = torch.load(last, weights_only=False)["env_state"]
    ranges = json.loads((run / "policy.json").read_text())["training"]["command_ranges"]
    want = [float(state[k]) for k in ("cmd_forward_range", "cmd_lin_range", "cmd_lin_range", "cmd_yaw_range")]
    assert [ranges[k] for k in ("forward", "backward", "lateral", "yaw")] == pytest.approx(want)
    # rollout on a chosen terrain with a fixed command
    play_base = ["--task", "casbot_student", "--load_run", "s", "--log_root", str(root), "--device", "cpu"]
    rollout = ["--steps", "5", "--terrain", "stairs_up", "--level", "1", "--command", "0.5", "0", "0"]
    assert play.main(play_base + rollout) == 0
    stats = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert stats["episodes"] >= 4 and stats["mean_tracking_error"] >= 0
    # headless video through MuJoCo's offscreen renderer
    from tests.conftest import HEADLESS_GL

    if HEADLESS_GL:  # a machine without EGL/OSMesa (some GPU boxes) cannot render
        video = run / "play.mp4"
        assert play.main(play_base + ["--steps", "6", "--video", str(video)]) == 0
        assert video.is_file() and video.stat().st_size > 1000


def test_stored_teacher_actions_equal_teacher_output(teacher_run, student_env):
    from cfg.agents import student_runner_cfg
    from tmp_rsl.runners import TMPRunner
    from tmp_rsl.teacher import load_teacher_spec

    _, run = teacher_run
    dims = {k: v.shape[-1] for k, v in student_env.get_observations().items()}
    spec = load_teacher_spec(run, run / "model_1.pt", dims, 12)
    cfg = student_runner_cfg().to_dict()
    cfg["teacher"] = spec
    cfg["num_steps_per_env"] = 3
    r = TMPRunner(student_env, cfg, log_dir=None, device="cpu")
    alg = r.alg
    obs = student_env.get_observations()
    with torch.inference_mode():
        for _ in range(3):
            a = alg.act(obs)
            obs, rew, d, ex = student_env.step(a)
            alg.process_env_step(obs, rew, d, ex)
    st = alg.storage
    with torch.no_grad():
        for t in range(3):
            expect = alg.teacher(st.observations[t])
            assert torch.allclose(st.teacher_actions[t], expect, atol=1e-6)
    # the teacher is frozen and deterministic
    assert not any(p.requires_grad for p in alg.teacher.parameters())
    assert not alg.teacher.training


def test_symmetric_student_update_forward_matches_its_actor(teacher_run, student_env):
    """With ``agent.symmetric_actor`` the TMP student's update pass (which keeps the first-layer
    features for the aux head) gives the symmetric actor's own mean, and the aux head's features are
    those of the observations themselves (the first half of the mirrored pair batch)."""
    from cfg.agents import student_runner_cfg
    from tmp_rsl.runners import TMPRunner
    from tmp_rsl.teacher import load_teacher_spec

    _, run = teacher_run
    dims = {k: v.shape[-1] for k, v in student_env.get_observations().items()}
    agent = student_runner_cfg()
    agent.symmetric_actor.enabled = True
    cfg = agent.to_dict()
    cfg["teacher"] = load_teacher_spec(run, run / "model_1.pt", dims, 12)
    alg = TMPRunner(student_env, cfg, log_dir=None, device="cpu").alg
    assert type(alg.actor).__name__ == "SymmetricMLPModel"
    obs = student_env.get_observations().clone()
    alg.actor.update_normalization(obs)  # non-trivial normaliser statistics
    alg.actor.update_normalization(obs * 2.0 + 1.0)
    with torch.no_grad():
        alg._actor_forward_keep_features(obs)
        mean_update = alg.actor.output_mean.clone()
        features = alg._shared_features.clone()
        expect = alg.actor(obs)  # the symmetric forward (deterministic mean)
        plain = alg.actor.mlp(alg.actor.get_latent(obs))  # the un-symmetrised MLP
    assert torch.allclose(mean_update, expect, atol=1e-6)
    assert not torch.allclose(mean_update, plain, atol=1e-4)
    assert torch.allclose(features, alg.aux_head.shared_features(obs), atol=1e-6)
    assert features.shape == (obs.batch_size[0], 1440)


def test_aux_head_shares_the_actors_first_layer(student_env):
    from rsl_rl.models import MLPModel

    obs = student_env.get_observations().clone()  # plain tensors (rollouts run in inference mode)
    actor = MLPModel(obs, {"actor": ["policy"]}, "actor", 12, [1440, 768, 256])
    aux = AuxHead(actor, 48, [768])
    assert aux.shared_features(obs).shape == (student_env.num_envs, 1440)
    own = {id(p) for p in aux.parameters()}
    assert id(actor.mlp[0].weight) not in own  # shared, not copied into the head
    loss = F.mse_loss(aux(obs), obs["aux"])
    loss.backward()
    assert actor.mlp[0].weight.grad is not None and actor.mlp[0].weight.grad.abs().sum() > 0
    assert actor.mlp[2].weight.grad is None  # deeper actor layers are not on the aux path


def test_discriminator_loss_against_hand_computation():
    """Tiny linear discriminator: logit = w . [s_norm, a] + b; every term by hand."""
    from tmp_rsl.algorithms.tmp_student import TMPStudent

    d = Discriminator(2, 1, [4])
    lin = torch.nn.Linear(3, 1)
    d.mlp = torch.nn.Sequential(lin)  # linear D: gradients and penalties have closed forms
    with torch.no_grad():
        lin.weight[:] = torch.tensor([[0.5, -1.0, 2.0]])
        lin.bias[:] = torch.tensor([0.1])
    alg = TMPStudent.__new__(TMPStudent)
    alg.discriminator = d
    alg.disc_pred_coef, alg.disc_grad_penalty_coef, alg.disc_weight_decay_coef = 0.5, 0.05, 0.5
    s = torch.tensor([[1.0, 2.0], [0.0, -1.0]])
    a_t = torch.tensor([[1.0], [0.0]])
    a_s = torch.tensor([[-1.0], [0.5]])
    loss, info = alg.discriminator_loss(s, a_t, a_s)
    # normaliser starts at mean 0, std 1 (eps 1e-2): s_norm = s / (1 + 1e-2)
    sn = s / (1.0 + 1e-2)
    w = torch.tensor([0.5, -1.0, 2.0])
    l_t = torch.cat([sn, a_t], 1) @ w + 0.1
    l_s = torch.cat([sn, a_s], 1) @ w + 0.1
    bce = (-F.logsigmoid(l_t)).mean() + (-F.logsigmoid(-l_s)).mean()
    grad_pen = w.square().sum()  # d logit / d input = w for every sample
    weight = w.square().mean()
    expect = 0.5 * bce + 0.05 * grad_pen + 0.5 * weight
    assert torch.allclose(info["disc_pred"], bce, atol=1e-5)
    assert torch.allclose(info["disc_grad_pen"], grad_pen, atol=1e-5)
    assert torch.allclose(info["disc_weight"], weight, atol=1e-6)
    assert torch.allclose(loss, expect, atol=1e-5)
    assert info["disc_acc_teacher"] == ((l_t > 0).float().mean())


def test_factorised_discriminator_equals_the_plain_mlp_on_the_concatenated_input():
    """Shared state projection + Gram-matrix penalty == mlp(cat(s_n, a)) + autograd input penalty,
    in value and in every parameter gradient of L_disc."""
    from tmp_rsl.algorithms.tmp_student import TMPStudent

    torch.manual_seed(0)
    d = Discriminator(6, 2, [16, 8])
    d.state_normalizer.update(torch.randn(64, 6) * 3.0 + 1.0)  # non-trivial mean / std
    s, a_t, a_s = torch.randn(32, 6), torch.randn(32, 2), torch.randn(32, 2)
    alg = TMPStudent.__new__(TMPStudent)
    alg.discriminator = d
    alg.disc_pred_coef, alg.disc_grad_penalty_coef, alg.disc_weight_decay_coef = 0.5, 0.05, 0.5
    for on in ("both", "teacher"):
        alg.disc_grad_penalty_on = on
        d.zero_grad()
        loss, info = alg.discriminator_loss(s, a_t, a_s)
        loss.backward()
        fast = [p.grad.clone() for p in d.mlp.parameters()]

        # reference: the plain MLP on the concatenated normalised input, penalty by autograd
        d.zero_grad()
        x_t = d.normalized_input(s, a_t).requires_grad_(True)
        x_s = d.normalized_input(s, a_s).requires_grad_(True)
        l_t, l_s = d.logits_from_input(x_t), d.logits_from_input(x_s)
        assert torch.allclose(d(s, a_t), l_t, atol=1e-6)
        pred = F.binary_cross_entropy_with_logits(l_t, torch.ones_like(l_t)) + F.binary_cross_entropy_with_logits(
            l_s, torch.zeros_like(l_s)
        )
        xs = [x_t, x_s] if on == "both" else [x_t]
        ls = [l_t, l_s] if on == "both" else [l_t]
        grads = torch.autograd.grad(sum(lg.sum() for lg in ls), xs, create_graph=True)
        pen = torch.cat([g.square().sum(-1) for g in grads]).mean()
        ref = 0.5 * pred + 0.05 * pen + 0.5 * d.weight_sq_mean()
        ref.backward()
        assert torch.allclose(info["disc_grad_pen"], pen.detach(), rtol=1e-5)
        assert torch.allclose(loss.detach(), ref.detach(), rtol=1e-5)
        for g_fast, p in zip(fast, d.mlp.parameters(), strict=True):
            assert torch.allclose(g_fast, p.grad, rtol=1e-4, atol=1e-6)


def test_adversarial_term_reaches_the_actions_but_not_the_discriminator():
    torch.manual_seed(0)
    d = Discriminator(6, 2, [16, 8])
    s, a = torch.randn(8, 6), torch.randn(8, 2, requires_grad=True)
    logit, _ = d.logits_from_projection(d.state_projection(s).detach(), a, detach_params=True)
    F.softplus(-logit).mean().backward()
    assert a.grad is not None and a.grad.abs().sum() > 0
    assert all(p.grad is None for p in d.parameters())
    # the same gradient as through the plain discriminator
    a2 = a.detach().clone().requires_grad_(True)
    F.softplus(-d.logits_from_input(d.normalized_input(s, a2))).mean().backward()
    assert torch.allclose(a.grad, a2.grad, atol=1e-6)


def test_gradient_penalty_on_teacher_samples_ignores_student_actions():
    from tmp_rsl.algorithms.tmp_student import TMPStudent

    torch.manual_seed(0)
    alg = TMPStudent.__new__(TMPStudent)
    alg.discriminator = Discriminator(4, 2, [16, 16])  # nonlinear: gradients differ per sample
    alg.disc_pred_coef, alg.disc_grad_penalty_coef, alg.disc_weight_decay_coef = 0.5, 0.05, 0.5
    s, a_t = torch.randn(32, 4), torch.randn(32, 2)
    a1, a2 = torch.randn(32, 2), 3.0 * torch.randn(32, 2)
    alg.disc_grad_penalty_on = "teacher"
    g1 = alg.discriminator_loss(s, a_t, a1)[1]["disc_grad_pen"]
    g2 = alg.discriminator_loss(s, a_t, a2)[1]["disc_grad_pen"]
    assert torch.allclose(g1, g2)
    alg.disc_grad_penalty_on = "both"
    b1 = alg.discriminator_loss(s, a_t, a1)[1]["disc_grad_pen"]
    b2 = alg.discriminator_loss(s, a_t, a2)[1]["disc_grad_pen"]
    assert not torch.allclose(b1, b2)


def test_learn_for_stops_at_the_time_limit_with_a_checkpoint(tmp_path, teacher_env):
    from cfg.agents import teacher_runner_cfg
    from tmp_rsl.runners import AtomicOnPolicyRunner

    cfg = teacher_runner_cfg().to_dict()
    cfg["save_interval"] = 1
    cfg["num_steps_per_env"] = 2
    runner = AtomicOnPolicyRunner(teacher_env, cfg, log_dir=str(tmp_path), device="cpu")
    ran = runner.learn_for(50, time_limit_s=1e-3)
    assert ran == 1  # the first chunk always runs, then the limit stops it
    assert runner.current_learning_iteration == 1
    assert (tmp_path / "model_0.pt").is_file()
    assert len(list(tmp_path.glob("events.out.tfevents*"))) == 1


def test_learn_for_under_a_time_limit_times_one_iteration_before_a_chunk(tmp_path, teacher_env):
    """A run resumed at iteration 3 with checkpoints every 50: without a limit the first chunk runs
    to 50 (48 iterations); under a limit that one iteration spends, only that iteration runs, and
    the call leaves its checkpoint at 3. With time to spare the lone first iteration writes none
    and the chunks after it end at the save iterations as without a limit (at an interval of 5:
    4-5, then 6, the last)."""
    from cfg.agents import teacher_runner_cfg
    from tmp_rsl.runners import AtomicOnPolicyRunner

    cfg = teacher_runner_cfg().to_dict()
    cfg.update(save_interval=50, num_steps_per_env=2, eval_interval=0)
    runner = AtomicOnPolicyRunner(teacher_env, cfg, log_dir=str(tmp_path / "a"), device="cpu")
    runner.current_learning_iteration = 3
    assert runner.learn_for(50, time_limit_s=1e-3) == 1 and runner.current_learning_iteration == 4
    assert [p.name for p in (tmp_path / "a").glob("model_*.pt")] == ["model_3.pt"]
    assert torch.load(tmp_path / "a" / "model_3.pt", weights_only=False)["iter"] == 3
    cfg["save_interval"] = 5
    runner = AtomicOnPolicyRunner(teacher_env, cfg, log_dir=str(tmp_path / "b"), device="cpu")
    runner.current_learning_iteration = 3
    assert runner.learn_for(4, time_limit_s=1e6) == 4 and runner.current_learning_iteration == 7
    assert sorted(p.name for p in (tmp_path / "b").glob("model_*.pt")) == ["model_5.pt", "model_6.pt"]


def test_checkpoints_carry_the_curriculum_and_resume_restores_it(tmp_path):
    """Terrain levels and command ranges are saved with the model; ``restore_env`` puts every
    world back on its saved block (and only then); another env count resamples the saved levels."""
    from cfg.agents import teacher_runner_cfg
    from tmp_rsl.runners import AtomicOnPolicyRunner

    cfg = small(teacher_env_cfg(), num_envs=4, levels=3)
    env = CasbotLocomotionEnv(cfg, "cpu")
    rcfg = teacher_runner_cfg().to_dict()
    runner = AtomicOnPolicyRunner(env, rcfg, log_dir=None, device="cpu")
    env.terrain_levels.copy_(torch.tensor([2, 0, 1, 2]))
    env.cmd_lin_range.fill_(0.9)
    runner.save(str(tmp_path / "model_5.pt"))
    saved = torch.load(tmp_path / "model_5.pt", weights_only=False)["env_state"]
    assert saved["terrain_levels"].tolist() == [2, 0, 1, 2] and float(saved["cmd_lin_range"]) == pytest.approx(0.9)

    env.terrain_levels.zero_()
    env.cmd_lin_range.fill_(0.5)
    runner.load(str(tmp_path / "model_5.pt"))  # evaluation / play: the env is left alone
    assert env.terrain_levels.tolist() == [0, 0, 0, 0] and float(env.cmd_lin_range) == pytest.approx(0.5)
    runner.load(str(tmp_path / "model_5.pt"), restore_env=True)
    assert env.terrain_levels.tolist() == [2, 0, 1, 2] and float(env.cmd_lin_range) == pytest.approx(0.9)
    origins = env.tterrain.origins[env.terrain_levels, env.terrain_cols]
    assert torch.allclose(env.env_origins, origins)
    assert torch.allclose(env.sim.qpos[:, :2], origins[:, :2], atol=cfg.spawn_xy_range + 1e-6)

    env8 = CasbotLocomotionEnv(small(teacher_env_cfg(), num_envs=8, levels=3), "cpu")
    env8.load_curriculum_state({**saved, "terrain_levels": torch.tensor([2, 2, 1, 2])})
    assert set(env8.terrain_levels.tolist()) <= {1, 2} and float(env8.cmd_lin_range) == pytest.approx(0.9)


def test_resume_floors_the_saved_command_ranges_at_the_configs():
    """A resume given wider initial command ranges than the checkpoint's trains at them (up to the
    limits); a curriculum that had widened past them keeps its own; with the curriculum off the
    config's ranges hold, narrower or not."""
    state = {"terrain_levels": torch.tensor([1, 0])}
    state.update(cmd_lin_range=torch.tensor(1.1), cmd_yaw_range=torch.tensor(0.7))

    def restored(**commands) -> tuple[float, float]:
        cfg = small(teacher_env_cfg(), num_envs=2, levels=3)
        for k, v in commands.items():
            setattr(cfg.commands, k, v)
        env = CasbotLocomotionEnv(cfg, "cpu")
        env.load_curriculum_state(dict(state))
        assert env.terrain_levels.tolist() == [1, 0]
        return float(env.cmd_lin_range), float(env.cmd_yaw_range)

    assert restored() == pytest.approx((1.1, 0.7))  # defaults 0.5 / 0.5: the saved ranges are wider
    assert restored(init_lin_vel=1.5, init_yaw=0.6) == pytest.approx((1.5, 0.7))
    assert restored(init_lin_vel=1.5, init_yaw=1.0) == pytest.approx((1.5, 1.0))  # the limits themselves
    with pytest.raises(ValueError, match="above commands.lin_vel_limit"):  # past them: refused
        restored(init_lin_vel=2.0)
    assert restored(curriculum=False, init_lin_vel=0.8, init_yaw=0.4) == pytest.approx((0.8, 0.4))


SYNTHETIC_DIMS = {"policy": 705, "privileged": 639, "critic": 780, "aux": 48, "disc_state": 2600}
"""The CASBOT SE's observation group widths, for TMPStudent tests on random observations (no env)."""


def _random_obs(n: int = 8):
    from tensordict import TensorDict

    return TensorDict({k: torch.randn(n, d) for k, d in SYNTHETIC_DIMS.items()}, batch_size=[n])


def _synthetic_student_cfg(**alg_overrides) -> dict:
    """The student runner config with a random teacher of the default architecture."""
    from rsl_rl.utils import resolve_class

    from cfg.agents import student_runner_cfg

    cfg = student_runner_cfg().to_dict()
    cfg["multi_gpu"] = None
    cfg["algorithm"].update(alg_overrides)
    tcls, tcfg = resolve_class(teacher_runner_cfg().to_dict()["actor"])
    teacher = tcls(_random_obs(), {"actor": ["policy", "privileged"]}, "actor", 12, **tcfg)
    cfg["teacher"] = {
        "actor": teacher_runner_cfg().to_dict()["actor"],
        "obs_groups": ["policy", "privileged"],
        "state_dict": teacher.state_dict(),
    }
    return cfg


def _build_student(cfg: dict, n: int = 8):
    """A TMPStudent in train mode for ``n`` synthetic envs."""
    import copy
    import types

    from tmp_rsl.algorithms import TMPStudent

    env = types.SimpleNamespace(num_envs=n, num_actions=12)
    alg = TMPStudent.construct_algorithm(_random_obs(n), env, copy.deepcopy(cfg), "cpu")
    alg.train_mode()
    return alg


def _synthetic_student(**alg_overrides):
    return _build_student(_synthetic_student_cfg(**alg_overrides)), _random_obs


def test_aux_loss_reductions_and_target_normalisation_by_hand():
    torch.manual_seed(0)
    pred, target = torch.randn(16, 48), 3.0 + 5.0 * torch.randn(16, 48)
    mean_alg, _ = _synthetic_student()
    sum_alg, _ = _synthetic_student(aux_loss_reduction="sum")
    by_hand = ((pred - target) ** 2).sum(-1).mean()  # the paper's E_t ||o_hat - o||^2
    assert float(sum_alg.aux_loss(pred, target)) == pytest.approx(float(by_hand), rel=1e-5)
    assert float(mean_alg.aux_loss(pred, target)) == pytest.approx(float(by_hand) / 48, rel=1e-5)

    norm_alg, obs = _synthetic_student(aux_target_norm=True)
    rollout = []
    for _ in range(norm_alg.storage.num_transitions_per_env):
        ob = obs()
        ob["aux"] = 3.0 + 5.0 * ob["aux"]
        rollout.append(ob["aux"])
        norm_alg.act(ob)
        norm_alg.process_env_step(ob, torch.randn(8), torch.zeros(8, dtype=torch.long), {})
    norm_alg.compute_returns(ob)
    std_buffer = norm_alg.aux_normalizer._std
    norm_alg.update()
    seen = torch.cat(rollout)
    m = norm_alg.aux_normalizer
    assert torch.allclose(m._mean[0], seen.mean(0), atol=1e-4)
    assert torch.allclose(m._std[0], seen.std(0, unbiased=False), atol=1e-4)
    assert m._std is std_buffer  # updated in place: a captured update step reads the new values
    z = (target - m._mean) / (m._std + m.eps)
    assert float(norm_alg.aux_loss(pred, target)) == pytest.approx(float(((pred - z) ** 2).mean()), rel=1e-5)
    # the statistics travel with the checkpoint
    fresh, _ = _synthetic_student(aux_target_norm=True)
    fresh.load(norm_alg.save(), None, strict=True)
    assert torch.equal(fresh.aux_normalizer._mean, m._mean)
    with pytest.raises(ValueError, match="aux_loss_reduction"):
        _synthetic_student(aux_loss_reduction="max")


def test_discriminator_reward_scores_the_mean_or_the_sampled_action():
    torch.manual_seed(0)
    for which in ("mean", "sampled"):
        alg, obs = _synthetic_student(disc_reward_action=which)
        ob = obs()
        actions = alg.act(ob)
        scored = alg.actor.output_mean if which == "mean" else actions
        with torch.no_grad():
            expected = F.softplus(alg.discriminator(ob["disc_state"], scored))
        assert torch.allclose(alg.transition.disc_reward, expected)
        assert not torch.allclose(actions, alg.actor.output_mean)  # the two choices differ
    with pytest.raises(ValueError, match="disc_reward_action"):
        _synthetic_student(disc_reward_action="teacher")


@pytest.mark.parametrize("aux_target_norm", [False, True])
def test_static_buffer_update_path_equals_the_regular_update(aux_target_norm):
    """``_update_static`` (what ``cuda_graph_update`` captures on CUDA) run eagerly gives the same
    parameters and logged terms as the regular mini-batch loop, and the observation normalisers
    keep their ``_std`` tensors (a captured step reads them by address)."""
    torch.manual_seed(0)
    n = 8
    cfg = _synthetic_student_cfg(aux_target_norm=aux_target_norm)
    steps = [(_random_obs(n), torch.randn(n)) for _ in range(cfg["num_steps_per_env"])]

    def build():
        torch.manual_seed(2)  # identical initial parameters
        alg = _build_student(cfg, n)
        torch.manual_seed(3)  # identical sampled actions
        disc = task = 0.0
        for ob, rew in steps:
            alg.act(ob)
            disc += alg.disc_reward_coef * float(alg.transition.disc_reward.mean())
            task += float(rew.abs().mean())
            alg.process_env_step(ob, rew, torch.zeros(n, dtype=torch.long), {})
        alg.compute_returns(steps[-1][0])
        alg.expected_share = disc / task
        return alg

    a, b = build(), build()
    b.cuda_graph_update_eager = True
    assert not b.graph_update_active  # CPU: never captured
    std_before = b.actor.obs_normalizer._std
    torch.manual_seed(1)
    out_a = a.update()
    torch.manual_seed(1)
    out_b = b.update()
    assert out_a.keys() == out_b.keys()
    # the weighted discriminator reward over |task reward|, summed over the rollout's steps
    assert out_a["disc_reward_share"] == pytest.approx(a.expected_share, rel=1e-5)
    for k in out_a:
        assert out_a[k] == pytest.approx(out_b[k], rel=1e-5, abs=1e-6), k
    for pa, pb in zip(a.discriminator.parameters(), b.discriminator.parameters(), strict=True):
        assert torch.allclose(pa, pb, atol=1e-6)
    for pa, pb in zip(a.actor.parameters(), b.actor.parameters(), strict=True):
        assert torch.allclose(pa, pb, atol=1e-6)
    assert b.actor.obs_normalizer._std is std_before
    assert torch.allclose(b.actor.obs_normalizer._std, a.actor.obs_normalizer._std)
    assert not torch.equal(std_before, torch.ones_like(std_before))  # the statistics did update

    # a failing capture (here: no CUDA) warns, switches the graph off and runs the same step eagerly
    c, d = build(), build()
    c.cuda_graph_update, c.GRAPH_WARMUP_STEPS = True, 0
    keys = c._update_keys()
    torch.manual_seed(1)
    with pytest.warns(UserWarning, match="capture of the update failed"):
        names_c, sums_c = c._update_static(keys, capture=True)
    torch.manual_seed(1)
    names_d, sums_d = d._update_static(keys, capture=False)
    assert names_c == names_d and torch.allclose(sums_c, sums_d, rtol=1e-5, atol=1e-6)
    assert not c.cuda_graph_update and c._graph is None
    for pc, pd in zip(c.actor.parameters(), d.actor.parameters(), strict=True):
        assert torch.allclose(pc, pd, atol=1e-6)


def test_student_feature_reusing_forward_equals_the_actor_forward(student_env):
    """TMPStudent's split forward (features kept for the aux head) = rsl-rl's MLPModel forward."""
    from cfg.agents import student_runner_cfg
    from tmp_rsl.runners import AtomicOnPolicyRunner, TMPRunner

    scfg = student_runner_cfg().to_dict()
    tr = teacher_runner_cfg().to_dict()
    t = AtomicOnPolicyRunner(student_env, tr, log_dir=None, device="cpu")
    scfg["teacher"] = {
        "actor": tr["actor"],
        "obs_groups": tr["obs_groups"]["actor"],
        "state_dict": t.alg.get_policy().state_dict(),
    }
    alg = TMPRunner(student_env, scfg, log_dir=None, device="cpu").alg
    obs = student_env.get_observations()
    alg.actor.update_normalization(obs)
    alg.actor(obs, stochastic_output=True)
    mean_ref, std_ref = alg.actor.output_mean.clone(), alg.actor.output_std.clone()
    alg._actor_forward_keep_features(obs)
    assert torch.allclose(alg.actor.output_mean, mean_ref) and torch.allclose(alg.actor.output_std, std_ref)
    assert torch.allclose(alg.aux_head.head(alg._shared_features), alg.aux_head(obs))


def test_packed_teacher_float32_and_half_act_like_the_run(teacher_run, student_env, tmp_path):
    """``python -m tmp_rsl.run_folder RUN OUT [--half]``: actor-only folders that are valid --teacher
    arguments; float32 acts identically, float16 weights within half precision, normaliser kept."""
    from rsl_rl.utils import resolve_class

    from tmp_rsl.run_folder import pack_actor
    from tmp_rsl.teacher import load_teacher_spec, resolve_teacher

    root, run = teacher_run
    dims = env_dims(student_env)
    obs = student_env.get_observations()

    def actions(folder):
        run_dir, ckpt = resolve_teacher(str(folder), folder.parent)
        spec = load_teacher_spec(run_dir, ckpt, dims, student_env.num_actions)
        cls, kw = resolve_class(spec["actor"])
        actor = cls(obs, {"teacher": spec["obs_groups"]}, "teacher", student_env.num_actions, **kw)
        actor.load_state_dict(spec["state_dict"])
        with torch.no_grad():
            return actor(obs), spec["state_dict"]

    full, full_sd = actions(run)
    f32 = pack_actor(run, tmp_path / "f32")
    f16 = pack_actor(run, tmp_path / "f16", half=True)
    a32, _ = actions(tmp_path / "f32")
    a16, sd16 = actions(tmp_path / "f16")
    assert torch.equal(a32, full)
    assert torch.allclose(a16, full, rtol=1e-2, atol=1e-2) and not torch.equal(a16, full)
    assert sd16["mlp.0.weight"].dtype == torch.float16 and sd16["obs_normalizer._mean"].dtype == torch.float32
    assert torch.equal(sd16["obs_normalizer._std"], full_sd["obs_normalizer._std"])
    assert f16.stat().st_size < 0.6 * f32.stat().st_size
    packed = torch.load(f32, weights_only=False)
    assert "critic_state_dict" not in packed
    # the curricula's state travels with the pack (an export reads its command ranges)
    state = torch.load(max(run.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1])), weights_only=False)
    assert torch.equal(packed["env_state"]["terrain_levels"], state["env_state"]["terrain_levels"])
    # the half-precision pack starts a student run
    rc = train.main(
        ["--task", "casbot_student", "--teacher", str(tmp_path / "f16"), "--max_iterations", "1"]
        + ["--run_name", "from_f16", "--log_root", str(root)]
        + ARGS
    )
    assert rc == 0 and (root / "casbot_student" / "from_f16" / "model_0.pt").is_file()


def test_packed_student_plays_without_its_teachers_checkpoint(teacher_run, tmp_path):
    """A student run records its teacher's actor class and groups (``teacher_spec``); its pack
    (``pack_actor``) loads for a rollout after the teacher's checkpoint is gone and acts exactly as
    the run did with its teacher at hand; without ``teacher_spec`` the error names ``--teacher``."""
    import shutil

    from runs import RunError
    from runs.loading import load_run
    from tmp_rsl.run_folder import pack_actor

    root, run = teacher_run
    teacher = tmp_path / "teacher"
    pack_actor(run, teacher, half=True)
    rc = train.main(
        ["--task", "casbot_student", "--teacher", str(teacher), "--max_iterations", "1"]
        + ["--run_name", "to_pack", "--log_root", str(root)]
        + ARGS
    )
    student = root / "casbot_student" / "to_pack"
    record = json.loads((student / "config.json").read_text())
    assert rc == 0 and record["teacher_spec"]["obs_groups"] == ["policy", "privileged"]
    pack_actor(student, tmp_path / "student")
    assert set(torch.load(tmp_path / "student" / "model_0.pt", weights_only=False)) == {
        "actor_state_dict",
        "iter",
        "infos",
        "env_state",
    }
    ref = load_run(None, student, device="cpu", num_envs=2)
    obs = ref.env.get_observations()
    with torch.no_grad():
        a_ref = ref.runner.get_inference_policy(device="cpu")(obs)
    shutil.rmtree(teacher)
    packed = load_run(None, tmp_path / "student", device="cpu", num_envs=2)
    with torch.no_grad():
        assert torch.equal(packed.runner.get_inference_policy(device="cpu")(obs), a_ref)
    record.pop("teacher_spec")
    (student / "config.json").write_text(json.dumps(record))
    with pytest.raises(RunError, match="pass --teacher"):
        load_run(None, student, device="cpu", num_envs=2)


def test_a_new_student_drives_its_teachers_servos(teacher_run, tmp_path):
    """The student imitates its teacher's actions, so a new student run takes the teacher record's
    control section: the derived servos of a run trained now, the stiff ones of a teacher whose
    record names them (a copy of the run's record with ``control.actuator`` = ``stiff``). The frozen
    teacher reads the student env's gait clock, so the gait section comes along too (a teacher
    whose clock stopped for standing commands gets a student env whose clock does)."""
    import shutil

    from cfg import get_task
    from runs.teacher import teacher_control

    student = get_task("casbot_student")
    assert student.env_cfg().control.actuator == "derived"
    _, run = teacher_run
    opts = train.parse_args(["--task", "casbot_student", "--teacher", str(run)])
    control, gait = teacher_control(opts, student)
    assert control.actuator == "derived" and gait == student.env_cfg().gait
    stiff = tmp_path / "stiff"
    stiff.mkdir()
    record = json.loads((run / "config.json").read_text())
    record["env"]["control"]["actuator"] = "stiff"
    record["env"]["gait"]["still_command"] = 0.1
    (stiff / "config.json").write_text(json.dumps(record))
    shutil.copy(next(run.glob("model_*.pt")), stiff / "model_0.pt")
    opts = train.parse_args(["--task", "casbot_student", "--teacher", str(stiff)])
    control, gait = teacher_control(opts, student)
    assert control.actuator == "stiff" and gait.still_command == 0.1
    built = build(
        train.parse_args(["--task", "casbot_student", "--teacher", str(stiff), *ARGS, "--log_root", str(tmp_path)])
    )
    env = built.runner.env
    assert env.cfg.gait.still_command == 0.1 and env.cfg.control.actuator == "stiff"
    env.close()


def test_shipped_teacher_loads_and_acts(student_env):
    """resources/teachers/casbot_teacher is a valid --teacher (dims checked) and acts finitely."""
    from pathlib import Path

    from rsl_rl.utils import resolve_class

    from tmp_rsl.teacher import load_teacher_spec, resolve_teacher

    root = Path(__file__).resolve().parents[1] / "resources" / "teachers" / "casbot_teacher"
    run_dir, ckpt = resolve_teacher(str(root), root.parent)
    spec = load_teacher_spec(run_dir, ckpt, env_dims(student_env), student_env.num_actions)
    cls, kw = resolve_class(spec["actor"])
    obs = student_env.get_observations()
    actor = cls(obs, {"teacher": spec["obs_groups"]}, "teacher", student_env.num_actions, **kw)
    actor.load_state_dict(spec["state_dict"])
    with torch.no_grad():
        a = actor(obs)
    assert a.shape == (student_env.num_envs, 12) and torch.isfinite(a).all()
    assert int(actor.obs_normalizer.count) > 0  # trained normaliser statistics came along


def _shipped_pack(command: list[float] | None, num_envs: int = 8, pack: str = "teachers/casbot_teacher"):
    """``(env, runner)`` of a shipped pack (``resources/<pack>``, default the teacher) as play.py
    rolls it out: ``num_envs`` robots at level 0 on the CPU, seed 0, ``command`` held (None: the
    env's own commands)."""
    from pathlib import Path

    from runs.loading import load_run, place

    folder = Path(__file__).resolve().parents[1] / "resources" / pack
    env, runner, _, _ = load_run(
        None, folder, device="cpu", num_envs=num_envs, seed=0, hold_command=command is not None
    )
    place(env, level=0, command=command)
    return env, runner


def test_shipped_teacher_stays_up_where_zero_actions_fall():
    """Behaviour of the shipped teacher against the PD stand (zero actions) under the paper's
    randomization, 8 robots at level 0 of the curriculum terrain for 250 control steps (5 s),
    commands from the initial 0.5 m/s range: the teacher falls at most twice, the stand at least 6
    times (measured with the shipped pack: 0 / 0 teacher falls and 22 / 20 stand falls for seeds
    0 / 1), and the teacher tracks the commands better (0.39 / 0.28 m/s against the stand's
    0.66 / 0.75)."""
    from runs.rollout import rollout

    results = {}
    for name in ("teacher", "zero"):
        env, runner = _shipped_pack(command=None)
        policy = runner.get_inference_policy(device=env.device)
        if name == "zero":
            policy = lambda obs: torch.zeros(env.num_envs, env.num_actions)  # noqa: E731
        results[name] = rollout(env, policy, 250)
    assert results["teacher"]["falls"] <= 2, results["teacher"]["falls"]
    assert results["zero"]["falls"] >= 6, results["zero"]["falls"]
    assert results["teacher"]["mean_tracking_error"] < results["zero"]["mean_tracking_error"]


def _held_command_rollout(
    command: list[float], num_envs: int = 8, steps: int = 200, pack: str = "teachers/casbot_teacher"
) -> tuple[torch.Tensor, torch.Tensor]:
    """A shipped pack's robots under a held ``(vx, vy, yaw)`` command: each robot's mean
    forward velocity [m/s] and body yaw rate [rad/s] over control steps 50 to ``steps``, both
    ``(num_envs,)``."""
    env, runner = _shipped_pack(command, num_envs, pack)
    env.cfg.commands.resample_time_s = 1e9  # hold the command
    policy = runner.get_inference_policy(device=env.device)
    obs, vx, wz = env.get_observations(), [], []
    for t in range(steps):
        with torch.inference_mode():
            obs, _, _, _ = env.step(policy(obs))
        if t >= 50:
            vx.append(env.base_lin_vel[:, 0].clone())
            wz.append(env.base_ang_vel[:, 2].clone())
    return torch.stack(vx).mean(0), torch.stack(wz).mean(0)


def test_shipped_teacher_walks_forward_under_a_forward_command():
    """The shipped teacher walks: 8 robots at level 0 under a held (vx, vy, yaw) = (0.5, 0, 0)
    command move forward at > 0.3 m/s on average over steps 50-200 (measured with the shipped pack:
    0.35 / 0.34 for seeds 0 / 1, slowest robot 0.27 / 0.30; a teacher that steps in place gives about
    0.1), and every robot moves forward."""
    per_robot, _ = _held_command_rollout([0.5, 0.0, 0.0])
    assert float(per_robot.mean()) > 0.3, per_robot
    assert bool((per_robot > 0.1).all()), per_robot


def test_shipped_teacher_turns_the_way_a_yaw_command_asks():
    """Under held yaw-rate commands of +0.5 and -0.5 rad/s (no walking command) the shipped teacher
    turns left and right: the mean yaw rates of 16 robots over steps 50-250 have opposite signs and
    are > 0.2 rad/s apart (measured with the shipped pack: +0.30 / -0.13 rad/s for seed 0, +0.29 / -0.11 for seed 1).
    A policy that does not follow yaw commands turns one way under both (the shipped student:
    +0.34 / +0.25), so the test tells the two apart."""
    left, right = (float(_held_command_rollout([0.0, 0.0, yaw], 16, 250)[1].mean()) for yaw in (0.5, -0.5))
    assert left > 0.0 > right and left - right > 0.2, (left, right)


def test_shipped_student_walks_forward_without_its_teacher_at_hand():
    """resources/students/casbot_student loads from its record alone (its teacher's checkpoint is
    not in the repository) and walks: 8 robots at level 0 under a held 0.5 m/s command move forward
    at > 0.3 m/s on average over steps 50-200, every robot forward (measured: 0.43 / 0.32 for seeds
    0 / 1, slowest robot 0.19 / 0.09)."""
    per_robot, _ = _held_command_rollout([0.5, 0.0, 0.0], pack="students/casbot_student")
    assert float(per_robot.mean()) > 0.3, per_robot
    assert bool((per_robot > 0.05).all()), per_robot


def test_slim_checkpoint_without_optimizer_loads_its_networks(teacher_run, tmp_path):
    """A checkpoint with the optimiser state dropped (how runs are shared) loads for play, evaluation
    and --resume: actor and critic come back, the optimiser starts fresh with a warning."""
    root, run = teacher_run
    full = torch.load(run / "model_1.pt", weights_only=False)
    slim = {k: v for k, v in full.items() if "optimizer" not in k}
    torch.save(slim, tmp_path / "model_1.pt")
    args = train.parse_args(["--task", "casbot_teacher", "--run_name", "slim", "--log_root", str(tmp_path)] + ARGS)
    runner, _, _ = build(args)
    with pytest.warns(UserWarning, match="no optimizer state"):
        runner.load(str(tmp_path / "model_1.pt"))
    for k, v in runner.alg.actor.state_dict().items():
        assert torch.equal(v, full["actor_state_dict"][k]), k
    for k, v in runner.alg.critic.state_dict().items():
        assert torch.equal(v, full["critic_state_dict"][k]), k
    assert runner.current_learning_iteration == full["iter"]


def test_deferred_episode_stats_equal_rsl_rl_bookkeeping():
    """The runner's sync-free episode bookkeeping fills rsl-rl's deques with the same returns and
    lengths, in the same order, and leaves the same running sums as rsl-rl's per-step version."""
    from rsl_rl.utils.logger import Logger

    from tmp_rsl.runners import DeferredEpisodeStats

    def logger():
        lg = Logger(None, {"algorithm": {}}, {}, 6, False, 1, 0, "cpu")
        lg.writer = object()  # bookkeeping runs only with a writer
        return lg

    stock, deferred = logger(), logger()
    stats = DeferredEpisodeStats(deferred)
    g = torch.Generator().manual_seed(0)
    for t in range(40):
        rewards = torch.rand(6, generator=g) - 0.3
        dones = torch.rand(6, generator=g) < 0.2
        extras = {"log": {"x": torch.tensor(float(t))}}
        stock.process_env_step(rewards, dones, extras)
        stats.process_env_step(rewards, dones, extras)
        if t % 24 == 23:  # an iteration ends: the runner flushes before logging
            stats.flush()
    stats.flush()
    assert len(stock.rewbuffer) > 20
    assert list(deferred.rewbuffer) == pytest.approx(list(stock.rewbuffer), abs=1e-6)
    assert list(deferred.lenbuffer) == list(stock.lenbuffer)
    assert torch.allclose(deferred.cur_reward_sum, stock.cur_reward_sum)
    assert torch.equal(deferred.cur_episode_length, stock.cur_episode_length)
    assert len(deferred.ep_extras) == len(stock.ep_extras) == 40


def test_bench_iteration_timing_includes_the_episode_bookkeeping(teacher_env):
    """bench.py times iterations as trained: the runner's episode bookkeeping runs every step (with
    a stand-in writer), and the runner's logger is left as it was."""
    from runs.benchmark import time_iteration
    from tmp_rsl.runners import AtomicOnPolicyRunner

    cfg = teacher_runner_cfg().to_dict()
    cfg["num_steps_per_env"] = 4
    runner = AtomicOnPolicyRunner(teacher_env, cfg, log_dir=None, device="cpu")
    collect, learn = time_iteration(runner, teacher_env, n=1)
    assert collect > 0 and learn > 0
    assert runner.logger.writer is None and runner.logger.ep_extras == []
    # 2 iterations x 4 steps were counted (episodes that ended restart at 0)
    assert 0 < float(runner.logger.cur_episode_length.max()) <= 8


# ---------------------------------------------------------------------- trust: checkpoints and inputs
class _Touch:
    """Pickles as a call of ``Path.touch(marker)``: what an unrestricted ``torch.load`` runs."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        from pathlib import Path

        return (Path.touch, (Path(self.marker),))


def test_a_crafted_pickle_is_refused_and_runs_no_code(teacher_run, tmp_path, capsys):
    """A checkpoint whose unpickling would create a marker file, given as --init_from, as the
    checkpoint of a --resume, as --teacher, to play.py, to the pack and slim tools: each refuses
    it with one error line (exit 2) and the marker is never created."""
    import shutil

    import play
    from tests.conftest import load_script
    from tmp_rsl.checkpoints import CheckpointError
    from tmp_rsl.run_folder import pack_actor

    root, run = teacher_run
    marker = tmp_path / "marker"
    evil = tmp_path / "evil" / "casbot_teacher" / "e"
    evil.mkdir(parents=True)
    shutil.copy(run / "config.json", evil / "config.json")
    torch.save({"actor_state_dict": _Touch(marker), "iter": 0}, evil / "model_0.pt")
    log = ["--log_root", str(tmp_path / "evil")]
    calls = [
        (train.main, ["--task", "casbot_teacher", "--init_from", str(evil / "model_0.pt"), "--run_name", "n"] + log),
        (train.main, ["--task", "casbot_teacher", "--resume", "--load_run", "e"] + log),
        (train.main, ["--task", "casbot_student", "--teacher", str(evil), "--run_name", "s"] + log),
        (play.main, ["--load_run", str(evil), "--device", "cpu", "--num_envs", "1", "--steps", "1"]),
        (load_script("tools/device/slim.py").main, [str(evil / "model_0.pt"), str(tmp_path / "slim.pt")]),
    ]
    for main, argv in calls:
        capsys.readouterr()
        assert main(argv + (ARGS if main is train.main else [])) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error:") and "holds an object other than tensors" in err[0], err
        assert not marker.exists(), argv
    with pytest.raises(CheckpointError, match="could run code"):
        pack_actor(evil, tmp_path / "pack")
    assert not marker.exists()
    assert not (tmp_path / "evil" / "casbot_teacher" / "n").exists()
    assert not (tmp_path / "evil" / "casbot_student").exists() and not (tmp_path / "slim.pt").exists()


@pytest.mark.parametrize("name", ["../../x", "/abs/x", "a/b", "..", ".", "sp ace", ""])
def test_run_names_are_plain_names(name, tmp_path, capsys):
    """--run_name is a folder name under LOG_ROOT/<task>/: a path, '.', '..' or other characters
    are refused with one error line, exit 2, and nothing written anywhere under tmp_path."""
    from pathlib import Path

    root = tmp_path / "a" / "b" / "logs"
    root.mkdir(parents=True)
    before = set(tmp_path.rglob("*"))
    assert train.main(["--task", "casbot_teacher", "--run_name", name, "--log_root", str(root)] + ARGS) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --run_name"), err
    assert set(tmp_path.rglob("*")) == before and not Path("/abs").exists()
    from runs.training import check_run_name

    for ok in ("t0", "run-1.b_2", "2024-01-01_10-00-00"):
        check_run_name(ok)


def test_learn_for_saves_once_per_interval_and_keeps_the_newest(tmp_path, teacher_env):
    """``learn_for`` checkpoints at the multiples of save_interval and at its end, each once (not
    twice per chunk); the folder keeps the ``keep_checkpoints`` newest plus the multiples of
    ``keep_every``; other model_*.pt names stay; a stale model_*.pt.tmp goes when the runner starts."""
    from cfg.agents import teacher_runner_cfg
    from tmp_rsl.runners import AtomicOnPolicyRunner

    def run(folder, keep, every, iterations=7):
        folder.mkdir()
        (folder / "model_3.pt.tmp").write_bytes(b"half written")
        (folder / "model_best.pt").write_bytes(b"the user's")
        cfg = teacher_runner_cfg().to_dict()
        cfg.update(save_interval=2, num_steps_per_env=2, keep_checkpoints=keep, keep_every=every)
        runner = AtomicOnPolicyRunner(teacher_env, cfg, log_dir=str(folder), device="cpu")
        assert not (folder / "model_3.pt.tmp").exists()
        saves = []
        stock = runner.alg.save
        runner.alg.save = lambda: saves.append(runner.current_learning_iteration) or stock()
        assert runner.learn_for(iterations) == iterations
        names = sorted(p.name for p in folder.glob("model_*"))
        return saves, names

    saves, names = run(tmp_path / "all", keep=0, every=0)
    assert saves == [0, 2, 4, 6]
    assert names == ["model_0.pt", "model_2.pt", "model_4.pt", "model_6.pt", "model_best.pt"]
    saves, names = run(tmp_path / "pruned", keep=2, every=4)
    assert saves == [0, 2, 4, 6]
    assert names == ["model_0.pt", "model_4.pt", "model_6.pt", "model_best.pt"]


def test_resume_keeps_the_runs_schedule_and_ignores_other_model_names(teacher_run, tmp_path, capsys):
    """A resume keeps the save_interval / keep_checkpoints the run recorded (config.json is not
    rewritten) unless a flag or --set item is given again; a model_best.pt in the folder is no
    checkpoint of the run: resume and play take the newest model_<it>.pt."""
    import shutil

    import play

    _, run = teacher_run
    copy = tmp_path / "casbot_teacher" / "r"
    shutil.copytree(run, copy)
    (copy / "model_best.pt").write_bytes((copy / "model_0.pt").read_bytes())
    record = json.loads((copy / "config.json").read_text())
    record["agent"]["save_interval"], record["agent"]["keep_checkpoints"] = 7, 3
    record["agent"]["run_name"] = "r"  # the copy's folder name
    (copy / "config.json").write_text(json.dumps(record))
    before = (copy / "config.json").read_text()
    resume = ["--task", "casbot_teacher", "--resume", "--load_run", "r", "--log_root", str(tmp_path)] + ARGS
    runner, _, _ = build(train.parse_args(resume))
    assert (runner.cfg["save_interval"], runner.cfg["keep_checkpoints"]) == (7, 3)
    latest = max(int(c.stem.split("_")[1]) for c in copy.glob("model_[0-9]*.pt"))
    assert runner.current_learning_iteration == latest + 1  # from the newest model_<it>.pt, not model_best.pt
    assert (copy / "config.json").read_text() == before
    runner, _, _ = build(train.parse_args(resume + ["--save_interval", "4", "--set", "agent.keep_checkpoints=2"]))
    assert (runner.cfg["save_interval"], runner.cfg["keep_checkpoints"]) == (4, 2)
    assert json.loads((copy / "config.json").read_text())["agent"]["save_interval"] == 4
    del runner
    capsys.readouterr()
    assert play.main(["--load_run", str(copy), "--device", "cpu", "--num_envs", "1", "--steps", "2"]) == 0
    assert f"checkpoint: {copy / f'model_{latest}.pt'}" in capsys.readouterr().out
    assert train.main(resume + ["--keep_checkpoints", "-1"]) == 2
    assert "--keep_checkpoints must be >= 0" in capsys.readouterr().err


def test_teacher_must_be_a_teacher_run_that_fits_its_record(teacher_run, tmp_path, capsys):
    """--teacher refuses a student run or pack (observation sizes alike) by its task, and a teacher
    whose checkpoint does not fit the actor its config.json describes; one error line, exit 2, and
    no run folder left behind."""
    import shutil
    from pathlib import Path

    root, run = teacher_run
    student_pack = Path(__file__).resolve().parents[1] / "resources" / "students" / "casbot_student"
    base = ["--task", "casbot_student", "--log_root", str(tmp_path), "--run_name", "s"] + ARGS
    assert train.main(base + ["--teacher", str(student_pack)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a run of 'casbot_student', not a teacher" in err[0], err
    other = tmp_path / "misfit"
    shutil.copytree(run, other)
    record = json.loads((other / "config.json").read_text())
    record["agent"]["actor"]["hidden_dims"] = [64, 64]
    (other / "config.json").write_text(json.dumps(record))
    assert train.main(base + ["--teacher", str(other)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not fit the actor its config.json describes" in err[0], err
    assert not (tmp_path / "casbot_student").exists()


def test_pack_takes_a_checkpoint_file_and_finds_a_pruned_teachers_record(tmp_path):
    """``pack_actor`` packs from a run folder or one of its checkpoint files; a student record
    without ``teacher_spec`` takes it from its teacher's ``config.json`` even when the teacher's
    checkpoint it names is gone (pruned, or from another machine)."""
    import shutil

    from tests.conftest import ROOT
    from tmp_rsl.run_folder import pack_actor, read_record

    teacher = tmp_path / "teacher"
    teacher.mkdir()
    shutil.copy(ROOT / "resources/teachers/casbot_teacher/config.json", teacher / "config.json")
    student = tmp_path / "student"
    shutil.copytree(ROOT / "resources/students/casbot_student", student)
    record = json.loads((student / "config.json").read_text())
    spec = record.pop("teacher_spec")
    record["teacher"] = str(teacher / "model_1110.pt")  # no such file any more
    (student / "config.json").write_text(json.dumps(record))
    ckpt = next(student.glob("model_*.pt"))
    out = pack_actor(ckpt, tmp_path / "pack")
    assert out.name == ckpt.name and read_record(tmp_path / "pack", sections=())["teacher_spec"] == spec


def test_evaluate_plays_the_mean_action_counts_after_warmup_and_trains_nothing(tmp_path, teacher_env):
    """``AtomicOnPolicyRunner.evaluate``: every step plays the actor's mean action for the step's
    observation, in eval mode; the returned ``/health/`` means and ``falls_per_robot`` are those of
    the steps after the warm-up (by hand: a fall in the warm-up and a time-out do not count, a fall
    after it does); no weight, rollout storage, logged step mean or episode record changes, and the
    episode bookkeeping restarts where an episode ended. ``learn_for`` evaluates at the first
    checkpoint from each multiple of ``eval_interval`` on, also when a call starts right after one
    (a resume), logs ``Eval/...`` at that iteration, and skips an evaluation past its time limit."""
    import math
    from pathlib import Path

    from runs.report import scalar_curves
    from tmp_rsl.runners import AtomicOnPolicyRunner

    cfg = teacher_runner_cfg().to_dict()
    cfg.update(save_interval=2, num_steps_per_env=2, eval_interval=3, eval_steps=6, eval_warmup=2)
    runner = AtomicOnPolicyRunner(teacher_env, cfg, log_dir=str(tmp_path), device="cpu")
    runner.logger.init_logging_writer()
    env = teacher_env
    env._reset_all()
    env.episode_length_buf[0] = env.max_episode_length - 4  # times out on the 4th step
    tilt = torch.tensor([math.cos(0.6), math.sin(0.6), 0.0, 0.0])  # 1.2 rad of roll: a fall on the next step
    seen, modes, stock_step = [], [], env.step

    def step(actions):
        k = len(seen)
        if k in (0, 2):  # world 2 falls in the warm-up, world 1 after it
            env.sim.qpos[2 if k == 0 else 1, 3:7] = tilt
        obs_before = env.get_observations()
        modes.append(runner.alg.actor.training)
        out = stock_step(actions)
        seen.append((obs_before, actions.clone(), env.terminated.clone(), out[3]["time_outs"].clone(), out[3]["log"]))
        return out

    weights = [p.detach().clone() for p in runner.alg.actor.parameters()]
    records = len(runner.logger.lenbuffer)
    env.step = step
    try:
        res = runner.evaluate(6, warmup=2)
    finally:
        del env.step
    assert len(seen) == 6 and modes == [False] * 6 and runner.alg.actor.training
    policy = runner.alg.get_policy()
    with torch.inference_mode():
        for obs, act, *_ in seen:
            assert torch.allclose(act, policy(obs), atol=1e-6)
    assert seen[0][2].tolist() == [False, False, True, False] and seen[2][2][1]
    assert seen[3][3][0] and not seen[3][2][0]  # world 0: a time-out, no fall
    counted = seen[2:]
    speed = sum(float(log["/health/speed_ratio"]) for *_, log in counted) / 4
    falls = sum(int(term.sum()) for _, _, term, _, _ in counted) / env.num_envs
    assert falls == 0.25 and res["falls_per_robot"] == pytest.approx(falls)
    assert res["/health/speed_ratio"] == pytest.approx(speed, abs=1e-6)
    assert {k for k in res if k != "falls_per_robot"} == {k for k in seen[0][4] if k.startswith("/health/")}
    assert all(torch.equal(a, b) for a, b in zip(weights, runner.alg.actor.parameters(), strict=True))
    assert runner.alg.storage.step == 0 and runner.logger.ep_extras == []
    assert len(runner.logger.lenbuffer) == records  # episodes that end in an evaluation are not recorded
    assert runner.logger.cur_episode_length[0] == 2  # world 0 restarted at its time-out, 2 steps before the end

    evaluated = []
    stock_eval = runner.evaluate
    runner.evaluate = lambda steps, warmup: (
        evaluated.append((runner.current_learning_iteration - 1, steps)) or (stock_eval(steps, warmup))
    )
    assert runner.learn_for(6) == 6  # chunks end at 0, 2, 4, 5: 3 is first passed at 4
    assert runner.learn_for(1) == 1  # a new call (a resume) from iteration 6, a multiple: due at once
    assert evaluated == [(4, 6), (6, 6)]
    curves = scalar_curves(Path(tmp_path), ["Eval/health/speed_ratio", "Eval/falls_per_robot"])
    assert curves["Eval/health/speed_ratio"][0] == [4, 6] and curves["Eval/falls_per_robot"][0] == [4, 6]
    runner.eval_interval = 1  # due at 7, but the time limit is spent by the chunk itself
    assert runner.learn_for(1, time_limit_s=1e-9) == 1 and evaluated[-1] == (6, 6)


def test_eval_schedule_out_of_range_is_one_clear_error(capsys, tmp_path):
    """A deterministic-evaluation schedule out of range: one error line, exit code 2, no run folder."""
    for items, message in (
        (["agent.eval_steps=10", "agent.eval_warmup=10"], "must exceed agent.eval_warmup"),
        (["agent.eval_interval=-1"], "agent.eval_interval must be an integer >= 0"),
    ):
        sets = [x for i in items for x in ("--set", i)]
        rc = train.main(
            ["--task", "casbot_teacher", *ARGS, "--max_iterations", "1", "--log_root", str(tmp_path), *sets]
        )
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and message in err[0], err
    assert not list(tmp_path.rglob("config.json"))
