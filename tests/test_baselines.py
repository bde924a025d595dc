"""The paper's baselines as tmp_rsl plugins: registry smoke test over every task, ROA and TS behaviour."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from cfg import TASKS, get_task
from tests.conftest import small
from tmp_rsl.algorithms.roa import linear_schedule


def _spec_from_untrained_teacher(env, teacher_task: str) -> dict:
    """A teacher spec (as load_teacher_spec returns) from a freshly built teacher-task actor."""
    from tmp_rsl.runners import AtomicOnPolicyRunner

    cfg = get_task(teacher_task).agent_cfg().to_dict()
    r = AtomicOnPolicyRunner(env, cfg, log_dir=None, device="cpu")
    return {
        "actor": cfg["actor"],
        "obs_groups": cfg["obs_groups"]["actor"],
        "state_dict": r.alg.get_policy().state_dict(),
        "path": None,
    }


@pytest.fixture(scope="module")
def envs():
    from envs.locomotion_env import CasbotLocomotionEnv

    made = {}

    def get(task):
        cfg = small(TASKS[task].env_cfg(), num_envs=4)
        key = (cfg.observations.groups, cfg.terrain.kind)
        if key not in made:
            made[key] = CasbotLocomotionEnv(cfg, "cpu")
        return made[key]

    return get


@pytest.mark.parametrize("name", sorted(TASKS))
def test_every_task_builds_steps_and_updates(name, envs):
    """Playground-style smoke test: build, one short iteration, shapes, finite, parameters move."""
    from runs.make import make_runner

    task = TASKS[name]
    env = envs(name)
    cfg = task.agent_cfg().to_dict()
    cfg["num_steps_per_env"] = 3
    if task.needs_teacher:
        cfg["teacher"] = _spec_from_untrained_teacher(env, task.teacher_task)
    runner = make_runner(task, env, cfg, None, "cpu")
    policy = runner.alg.get_policy()
    before = [p.detach().clone() for p in policy.parameters()]
    assert runner.learn_for(1) == 1
    obs = env.get_observations()
    with torch.no_grad():
        a = runner.get_inference_policy("cpu")(obs)
    assert a.shape == (env.num_envs, env.num_actions) and torch.isfinite(a).all()
    assert all(torch.isfinite(v).all() for v in obs.values())
    moved = [not torch.equal(b, p) for b, p in zip(before, policy.parameters(), strict=True)]
    assert any(moved), f"{name}: no policy parameter changed in one update"


def test_oracle_and_baseline_observation_sets():
    o = get_task("casbot_oracle").agent_cfg().obs_groups
    b = get_task("casbot_baseline").agent_cfg().obs_groups
    assert o == {"actor": ["critic"], "critic": ["critic"]}  # noise-free state history for both
    assert b == {"actor": ["policy"], "critic": ["critic"]}  # asymmetric


def test_linear_schedule_hand_values():
    s = (0.0, 0.1, 2000, 3000)
    assert linear_schedule(0, s) == 0.0
    assert linear_schedule(2000, s) == 0.0
    assert linear_schedule(2500, s) == pytest.approx(0.05)
    assert linear_schedule(3000, s) == pytest.approx(0.1)
    assert linear_schedule(9000, s) == pytest.approx(0.1)


def _roa_runner(env, **alg):
    from tmp_rsl.runners import AtomicOnPolicyRunner

    cfg = get_task("casbot_roa").agent_cfg().to_dict()
    cfg["num_steps_per_env"] = 3
    cfg["algorithm"].update(alg)
    return AtomicOnPolicyRunner(env, cfg, log_dir=None, device="cpu")


def test_roa_switch_schedule_optimizers_and_deployment(envs):
    env = envs("casbot_roa")
    runner = _roa_runner(env, dagger_update_freq=2, priv_reg_coef_schedule=[0.0, 1.0, 0, 2])
    alg, actor = runner.alg, runner.alg.actor
    adapt_ids = {id(p) for p in actor.adaptation.parameters()}
    ppo_ids = {id(p) for g in alg.optimizer.param_groups for p in g["params"]}
    assert not adapt_ids & ppo_ids  # phi is trained by its own optimiser only
    assert {id(p) for g in alg.adapt_optimizer.param_groups for p in g["params"]} == adapt_ids
    enc0 = [p.detach().clone() for p in actor.encoder.parameters()]
    phi0 = [p.detach().clone() for p in actor.adaptation.parameters()]
    seen = []
    for _ in range(3):
        seen.append(actor.use_adapted)
        runner.learn_for(1)
    assert seen == [True, False, True]  # iterations 0, 2, ... roll out on z_hist
    assert alg.priv_reg_coef == pytest.approx(1.0)  # schedule reached its end value at update 2
    assert any(not torch.equal(a, b) for a, b in zip(enc0, actor.encoder.parameters(), strict=True))
    assert any(not torch.equal(a, b) for a, b in zip(phi0, actor.adaptation.parameters(), strict=True))

    # deployment: eval mode acts on z_hist, so the privileged input has no effect
    actor.eval()
    obs = env.get_observations()
    noisy = obs.clone()
    noisy["privileged"] = torch.randn_like(noisy["privileged"]) * 5.0
    with torch.no_grad():
        assert torch.allclose(actor(obs), actor(noisy))
        exp = actor.as_jit()
        assert exp.input_size == obs["policy"].shape[-1]
        assert torch.allclose(exp(obs["policy"]), actor(obs), atol=1e-5)
    actor.train()
    with torch.no_grad():
        actor.use_adapted = False
        assert not torch.allclose(actor(obs), actor(noisy))  # training acts on z_priv


def test_roa_checkpoint_restores_update_counter(envs, tmp_path):
    env = envs("casbot_roa")
    r1 = _roa_runner(env, dagger_update_freq=3)
    r1.learn_for(2)
    r1.save(str(tmp_path / "m.pt"))
    r2 = _roa_runner(env, dagger_update_freq=3)
    r2.load(str(tmp_path / "m.pt"))
    assert r2.alg.num_updates == 2 and r2.alg.actor.use_adapted is False


def test_encoder_model_forward_by_hand_and_export(envs):
    from tmp_rsl.models import EncoderMLPModel

    env = envs("casbot_ts_teacher")
    obs = env.get_observations()
    m = EncoderMLPModel(
        obs, {"actor": ["policy", "privileged"]}, "actor", 12, encoder_groups=["privileged"], hidden_dims=[32]
    ).eval()
    x = torch.cat([obs["policy"], obs["privileged"]], dim=-1)
    p = obs["policy"].shape[-1]
    with torch.no_grad():
        want = m.mlp(torch.cat([x[:, :p], m.encoder(x[:, p:])], dim=-1))
        assert torch.allclose(m(obs), want)
        assert torch.allclose(m.as_jit()(x), want)
    with pytest.raises(ValueError, match="encoder_groups"):
        EncoderMLPModel(obs, {"actor": ["policy"]}, "actor", 12, encoder_groups=["privileged"])


def test_ts_student_imitates_teacher_actions_and_latent(envs):
    """DAgger on a fixed rollout: action and latent errors fall; the teacher stays frozen."""
    from tmp_rsl.runners import TMPRunner

    torch.manual_seed(0)  # the student's init and the rollout's draws, whatever the earlier tests used

    env = envs("casbot_ts_student")
    cfg = get_task("casbot_ts_student").agent_cfg().to_dict()
    cfg["num_steps_per_env"] = 8
    cfg["teacher"] = _spec_from_untrained_teacher(env, "casbot_ts_teacher")
    runner = TMPRunner(env, cfg, log_dir=None, device="cpu")
    alg = runner.alg
    obs = env.get_observations()
    with torch.inference_mode():
        for _ in range(cfg["num_steps_per_env"]):
            a = alg.act(obs)
            obs, rew, dones, extras = env.step(a)
            alg.process_env_step(obs, rew, dones, extras)
    st = alg.storage
    saved = (st.observations.clone(), st.privileged_actions.clone(), st.step)
    flat = saved[0].flatten(0, 1)
    target = saved[1].flatten(0, 1)

    def errors():
        with torch.no_grad():
            act = alg.student(flat)
            z = alg.student.last_latent
            return float((act - target).square().mean()), float((z - alg.teacher.encode(flat)).square().mean())

    teacher0 = [p.clone() for p in alg.teacher.parameters()]
    e0 = errors()
    for _ in range(8):  # on 32 samples the first updates can raise the action error before it falls
        st.observations.copy_(saved[0])
        st.privileged_actions.copy_(saved[1])
        st.step = saved[2]
        out = alg.update()
    e1 = errors()
    assert set(out) == {"behavior", "latent"}
    assert e1[0] < 0.5 * e0[0], (e0, e1)
    assert e1[1] < 0.5 * e0[1], (e0, e1)
    assert all(torch.equal(a, b) for a, b in zip(teacher0, alg.teacher.parameters(), strict=True))


def test_ts_teacher_latent_comes_from_privileged_only(envs):
    from tmp_rsl.models import EncoderMLPModel

    env = envs("casbot_ts_teacher")
    obs = env.get_observations()
    cfg = get_task("casbot_ts_teacher").agent_cfg().to_dict()["actor"]
    kw = {k: v for k, v in cfg.items() if k != "class_name"}
    m = EncoderMLPModel(obs, {"actor": ["policy", "privileged"]}, "actor", 12, **kw)
    other = TensorDict({k: v.clone() for k, v in obs.items()}, batch_size=obs.batch_size)
    other["policy"] = torch.randn_like(other["policy"])
    with torch.no_grad():
        assert torch.allclose(m.encode(obs), m.encode(other))


@pytest.mark.parametrize("name", ["casbot_student", "casbot_roa"])
def test_mixed_precision_updates_stay_finite(name, envs):
    """rsl-rl's use_mixed_precision (bfloat16 autocast) also drives our own update loops."""
    from runs.make import make_runner

    task = TASKS[name]
    env = envs(name)
    cfg = task.agent_cfg().to_dict()
    cfg["num_steps_per_env"] = 3
    cfg["algorithm"]["use_mixed_precision"] = True
    if task.needs_teacher:
        cfg["teacher"] = _spec_from_untrained_teacher(env, task.teacher_task)
    runner = make_runner(task, env, cfg, None, "cpu")
    runner.learn_for(1)
    assert all(torch.isfinite(p).all() for p in runner.alg.get_policy().parameters())
