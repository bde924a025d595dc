"""Throughput of the simulation stack: raw physics, full env step and PPO iterations (``bench.py``).

Raw physics is the same model and terrain stepped by ``envs.sim.Simulation`` alone (same CUDA
graph of ``decimation`` substeps), so ``env / raw`` is the cost of everything the env adds.
``check_graph`` compares the captured step graphs with the eager path; ``profile_env`` and
``profile_update`` write torch.profiler tables of an env step and of an iteration.
"""

from __future__ import annotations

import json
import time

import torch

from cfg.agents import PPOCfg
from runs import RunError
from runs.make import make_env, make_runner, task_named


def _sync(device: str) -> None:
    """Wait for the device's queued work (CUDA), so a timer reads what ran."""
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def bench_env(
    num_envs: int, device: str, steps: int, levels: int, scope: str = "env", tile_blocks: int | None = None
) -> tuple[dict, object]:
    """Raw physics and env steps per second of the teacher env at ``num_envs`` with the step graph
    ``scope`` (and heightfield tiles of ``tile_blocks`` blocks); returns ``(row, env)``."""
    from envs.sim import Simulation

    task = task_named("casbot_teacher")
    cfg = task.env_cfg()
    cfg.num_envs = num_envs
    cfg.terrain.num_levels = levels
    cfg.sim.graph_scope = scope
    if tile_blocks is not None:
        cfg.terrain.hfield_tile_blocks = tile_blocks
    env = make_env(task, cfg, device)
    dec = cfg.sim.decimation

    # raw physics on an identical simulation (own data, same model and graph shape)
    sim = Simulation(env.mjm, num_envs, cfg.sim, device)
    sim.qpos.copy_(env.sim.qpos)
    sim.ctrl_sub.copy_(env.default_dof_pos.expand(dec, num_envs, -1))
    for _ in range(3):
        sim.step()
    _sync(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    _sync(device)
    raw = num_envs * steps * dec / (time.perf_counter() - t0)
    del sim

    actions = torch.zeros(num_envs, env.num_actions, device=device)
    for _ in range(env.step_graph.WARMUP_STEPS + 2):
        env.step(actions)
    _sync(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(torch.randn_like(actions) * 0.3)
    _sync(device)
    el = time.perf_counter() - t0
    env_steps = num_envs * steps / el
    out = {
        "num_envs": num_envs,
        "graph_scope": env.step_graph.scope if (env.step_graph.captured or scope == "physics") else "eager",
        "requested_scope": scope,
        "hfield_tile_blocks": cfg.terrain.hfield_tile_blocks,
        "hfield_tiles": env.mjm.nhfield,
        "raw_physics_steps_per_s": raw,
        "env_steps_per_s": env_steps,
        "env_physics_steps_per_s": env_steps * dec,
        "env_over_raw": env_steps * dec / raw,
        "faults": int(env.faults.count),
        "overflow_bits": {k: v for k, v in env.faults.overflow_bit_counts.items() if v},
    }
    return out, env


def check_graph(num_envs: int, device: str, levels: int, steps: int = 40) -> dict:
    """The captured step graphs (``env``, ``split``) give the same trajectory as the eager path.

    Randomization, noise and pushes off, every state the env keeps only on request switched on (the
    reward terms' ``needs``: feet air time, foot slide, the filtered yaw rate; the commanded path of
    the ``commanded_path`` demotion; a command stage; the gait clock that stops for standing commands), the same
    small action sequence on every env; also after ``place_envs`` (eager work between replays).
    Returns ``{phase: {scope: max abs differences}}`` against the eager path; ``eager_twin`` is a
    second eager env against the same reference: MuJoCo-Warp on a GPU is not bitwise repeatable
    (contact sums in atomics), so that row is the noise floor the graph rows are to be read against
    (it grows with ``steps``: contact dynamics amplify).
    """
    task = task_named("casbot_teacher")
    scopes = ("env", "split", "eager_twin", "physics")  # physics = eager torch work, the reference
    envs = []
    for scope in scopes:
        cfg = task.env_cfg()
        cfg.num_envs, cfg.terrain.num_levels = num_envs, levels
        cfg.randomization.enabled = False
        cfg.observations.noise.enabled = False
        cfg.rewards.feet_air_time.weight = 0.5
        cfg.rewards.feet_slide.weight = -0.5
        cfg.rewards.tracking_ang_vel.params["filter_s"] = 0.25
        cfg.terrain.demotion = "commanded_path"  # the commanded path integrated every step
        cfg.commands.curriculum_stages = ((5, 0.8, 0.6, 0.6),)  # the step count: a stage opens under replay
        cfg.gait.still_command = 0.1  # the stopped gait clock of the worlds commanded to stand
        cfg.rewards.contact_pattern.weight = 0.5
        cfg.sim.graph_scope = "physics" if scope == "eager_twin" else scope
        envs.append(make_env(task, cfg, device))
    g = torch.Generator(device=device).manual_seed(0)
    acts = [0.1 * torch.randn(num_envs, 12, device=device, generator=g) for _ in range(steps)]
    out: dict = {}
    for phase in ("steps", "after_place_envs"):
        if phase == "after_place_envs":
            lv = torch.arange(num_envs, device=device) % levels
            cols = torch.arange(num_envs, device=device) % envs[0].cfg.terrain.num_terrains
            for e in envs:
                torch.manual_seed(1)  # the same spawn poses and commands in every env
                e.place_envs(lv, cols)
        res = []
        for e in envs:
            dones = torch.zeros(num_envs, dtype=torch.bool, device=device)
            for a in acts:
                obs, rew, d, _ = e.step(a)
                dones |= d
            cm = e.command_manager
            ranges = torch.stack([cm.forward_range, cm.lin_range, cm.yaw_range, cm.steps.float()])
            res.append((obs, rew, dones, e.base_lin_vel.clone(), e.sim.qpos.clone(), ranges))
        o2, r2, d2, v2, q2, c2 = res[-1]
        out[phase] = {}
        for scope, e, (o1, r1, d1, v1, q1, c1) in zip(scopes[:-1], envs[:-1], res[:-1], strict=True):
            alive = ~(d1 | d2)
            out[phase][scope] = {
                "graph_captured": e.step_graph.captured or scope == "eager_twin",
                "done_fraction": float((d1 | d2).float().mean()),
                "max_abs_policy_obs": float((o1["policy"] - o2["policy"])[alive].abs().max()),
                "max_abs_critic_obs": float((o1["critic"] - o2["critic"])[alive].abs().max()),
                "max_abs_reward": float((r1 - r2)[alive].abs().max()),
                "max_abs_base_lin_vel_attr": float((v1 - v2)[alive].abs().max()),
                "max_abs_qpos": float((q1 - q2)[alive].abs().max()),
                "qpos_moved": float((q1 - e.default_qpos).abs().mean()),
                "max_abs_command_curriculum": float((c1 - c2).abs().max()),  # ranges and step count
                "forward_range": float(c1[0]),
            }
    return out


def profile_update(runner, env, path: str, label: str) -> None:
    """torch.profiler table (top kernels by CUDA time) of one collect + one update."""
    from torch.profiler import ProfilerActivity, profile

    time_iteration(runner, env, n=1)  # warm
    acts = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if env.device.type == "cuda" else [])
    sort = "cuda_time_total" if env.device.type == "cuda" else "cpu_time_total"
    with profile(activities=acts) as prof:
        time_iteration(runner, env, n=1)
    with open(path, "a") as f:
        f.write(f"\n===== {label} =====\n")
        f.write(prof.key_averages().table(sort_by=sort, row_limit=25))


def time_iteration(runner, env, n: int = 2) -> tuple[float, float]:
    """Mean (collect, learn) seconds of ``n`` PPO iterations (rsl-rl's loop, timed per phase).

    Collection includes the runner's episode bookkeeping as in training (``logger.process_env_step``
    every step, its flush once per iteration), with a stand-in writer, since the bench runner logs
    nothing.
    """
    alg = runner.alg
    obs = env.get_observations()
    alg.train_mode()
    logger, writer = runner.logger, runner.logger.writer
    if writer is None:
        logger.writer = object()  # bookkeeping runs only with a writer; nothing is written
    flush = getattr(getattr(runner, "episode_stats", None), "flush", lambda: None)
    col, lrn = [], []
    for _ in range(n + 1):
        _sync(env.device.type)
        t0 = time.perf_counter()
        with torch.inference_mode():
            for _ in range(runner.cfg["num_steps_per_env"]):
                actions = alg.act(obs)
                obs, rew, dones, extras = env.step(actions)
                alg.process_env_step(obs, rew, dones, extras)
                logger.process_env_step(rew, dones, extras)
            alg.compute_returns(obs)
            flush()
        _sync(env.device.type)
        t1 = time.perf_counter()
        alg.update()
        _sync(env.device.type)
        t2 = time.perf_counter()
        col.append(t1 - t0)
        lrn.append(t2 - t1)
    logger.writer = writer
    logger.ep_extras.clear()
    return sum(col[1:]) / n, sum(lrn[1:]) / n


VARIANTS = {
    "default": {},
    "gp_teacher": {"disc_grad_penalty_on": "teacher"},
    "bf16": {"use_mixed_precision": True},
    "graph": {"cuda_graph_update": True},
    "sym": {},  # agent.symmetric_actor (the actor runs its mirrored pair batch): see runner_cfg
    # the teacher under the paper's algorithm table, PPOCfg's defaults (the default: cfg.agents.walking_update)
    "paper_update": {
        k: getattr(PPOCfg(), k) for k in ("clip_param", "num_learning_epochs", "num_mini_batches", "entropy_coef")
    },
}
"""Algorithm overrides a ``--student_variants`` / ``--teacher_variants`` name may combine with ``+``."""


def variant_overrides(name: str, student: bool) -> dict:
    """The algorithm overrides of a variant name (``VARIANTS`` joined by ``+``); an unknown name, or
    a student variant for the teacher, raises ``RunError``."""
    out: dict = {}
    for part in name.split("+"):
        if part not in VARIANTS:
            raise RunError(f"unknown variant {part!r} (known: {', '.join(VARIANTS)})")
        if part in ("gp_teacher", "graph") and not student:
            raise RunError(f"{part} is a student (TMPStudent) variant")
        if part == "paper_update" and student:
            raise RunError(f"{part} is a teacher variant (the students keep the paper's update)")
        out.update(VARIANTS[part])
    return out


def runner_cfg(make_cfg, variant: str) -> dict:
    """The runner dict of ``make_cfg()`` (a ``RunnerCfg`` factory) with ``variant``'s overrides;
    ``sym`` turns on ``agent.symmetric_actor``."""
    agent = make_cfg()
    agent.symmetric_actor.enabled = "sym" in variant.split("+")
    d = agent.to_dict()
    d["algorithm"].update(variant_overrides(variant, student=d["algorithm"]["class_name"] != "PPO"))
    return d


def bench_iterations(
    num_envs: int,
    device: str,
    levels: int,
    profile_path: str | None = None,
    teacher_variants: tuple[str, ...] = ("default",),
    student_variants: tuple[str, ...] = ("default",),
) -> dict:
    """Teacher and student iteration timings; keys ``teacher_*`` / ``student_*`` are the first
    variants, further variants get ``teacher[<name>]_*`` / ``student[<name>]_*``."""
    teacher, student = task_named("casbot_teacher"), task_named("casbot_student")

    def key(who: str, variant: str, i: int) -> str:
        return who if i == 0 else f"{who}[{variant}]"

    out = {}
    cfg = teacher.env_cfg()
    cfg.num_envs, cfg.terrain.num_levels = num_envs, levels
    env = make_env(teacher, cfg, device)
    spec = None
    for i, v in enumerate(teacher_variants):
        tcfg = runner_cfg(teacher.agent_cfg, v)
        tr = make_runner(teacher, env, tcfg, None, device)
        c, u = time_iteration(tr, env)
        k = key("teacher", v, i)
        out.update({f"{k}_collect_s": c, f"{k}_learn_s": u, f"{k}_iter_s": c + u})
        print(json.dumps({k: {"collect_s": c, "learn_s": u}}), flush=True)  # partial results survive a kill
        if profile_path and i == 0:
            profile_update(tr, env, profile_path, f"teacher iteration, {num_envs} envs")
        if spec is None:
            spec = {
                "actor": teacher.agent_cfg().to_dict()["actor"],
                "obs_groups": ["policy", "privileged"],
                "state_dict": tr.alg.get_policy().state_dict(),
                "path": None,
            }
        del tr
    del env
    cfg = student.env_cfg()
    cfg.num_envs, cfg.terrain.num_levels = num_envs, levels
    env = make_env(student, cfg, device)
    for i, v in enumerate(student_variants):
        scfg = runner_cfg(student.agent_cfg, v)
        scfg["teacher"] = spec
        k = key("student", v, i)
        try:
            sr = make_runner(student, env, scfg, None, device)
            c, u = time_iteration(sr, env)
        except Exception as e:  # a failing variant is reported, the other rows still run
            if i == 0:
                raise
            import traceback

            traceback.print_exc()
            out[f"{k}_error"] = f"{type(e).__name__}: {e}"
            continue
        out.update({f"{k}_collect_s": c, f"{k}_learn_s": u, f"{k}_iter_s": c + u})
        out[f"{k}_over_teacher"] = (c + u) / out["teacher_iter_s"]
        print(json.dumps({k: {"collect_s": c, "learn_s": u, "over_teacher": out[f"{k}_over_teacher"]}}), flush=True)
        if profile_path and i == 0:
            profile_update(sr, env, profile_path, f"student iteration, {num_envs} envs")
        del sr
    out["student_over_teacher"] = out["student_iter_s"] / out["teacher_iter_s"]
    return out


def profile_env(num_envs: int, device: str, levels: int, path: str, steps: int = 10) -> dict:
    """Kernel time per env phase (the ``env/...`` ranges), eager torch + physics graph, ``steps`` steps.

    Kernel time is what a captured graph replays (minus launch gaps), so the split shows where the
    env step's device time goes. Appends the tables to ``path``; returns ``{range: ms per step}``.
    """
    from torch.profiler import ProfilerActivity, profile

    task = task_named("casbot_teacher")
    cfg = task.env_cfg()
    cfg.num_envs, cfg.terrain.num_levels = num_envs, levels
    cfg.sim.graph_scope = "physics"
    env = make_env(task, cfg, device)
    a = torch.zeros(num_envs, env.num_actions, device=device)
    for _ in range(env.step_graph.WARMUP_STEPS + 3):
        env.step(a)
    _sync(device)
    acts = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if device.startswith("cuda") else [])
    with profile(activities=acts) as prof:
        for _ in range(steps):
            env.step(torch.randn_like(a) * 0.3)
        _sync(device)
    events = prof.key_averages()

    def dev_us(e) -> float:
        return float(getattr(e, "device_time_total", getattr(e, "cuda_time_total", 0.0)))

    def cpu_us(e) -> float:
        return float(e.cpu_time_total)

    t = dev_us if device.startswith("cuda") else cpu_us
    # the CPU-side range rows: their device time is the sum of the kernels launched inside (the
    # GPU-side rows of the same name are spans on the GPU timeline, idle gaps included)
    cpu_rows = [e for e in events if e.key.startswith("env/") and e.device_type == torch.autograd.DeviceType.CPU]
    ranges = {e.key: t(e) / steps / 1e3 for e in cpu_rows}
    with open(path, "a") as f:
        kind = "kernel" if t is dev_us else "cpu"
        f.write(f"\n===== env step phases, {num_envs} envs, ms per step ({kind} time) =====\n")
        for k, v in sorted(ranges.items()):
            f.write(f"{k:40s} {v:8.3f}\n")
        sort = "cuda_time_total" if device.startswith("cuda") else "cpu_time_total"
        f.write(events.table(sort_by=sort, row_limit=40))
    return ranges
