"""Throughput benchmark: raw physics vs full env step vs PPO iterations, at one or more env counts.

    python bench.py --num_envs 8 --device cpu                     # CPU smoke run
    python bench.py --num_envs 1024 4096 8192 16384 --iterations  # GPU table (+ teacher/student iteration)
    python bench.py --num_envs 4096 --check_graph --profile prof.txt  # graph == eager, profiler tables

Raw physics = the same model and terrain stepped by ``envs.sim.Simulation`` alone (same CUDA graph
of ``decimation`` substeps), so ``env / raw`` is the cost of everything the env adds. On CUDA each
env count is measured with the whole env step in one CUDA graph (``graph_scope=env``, the default)
and with only the physics captured (``graph_scope=physics``: the torch work launched eagerly around
the physics graph) unless ``--graph_scope`` narrows it. All numbers of one call come from the same process and device.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def set_tf32(on: bool) -> None:
    """TF32 tensor-core matmuls for float32 (CUDA only; no effect on the CPU)."""
    torch.backends.cuda.matmul.allow_tf32 = on
    torch.backends.cudnn.allow_tf32 = on


def bench_env(
    num_envs: int, device: str, steps: int, levels: int, scope: str = "env", tile_blocks: int | None = None
) -> tuple[dict, object]:
    from cfg import teacher_env_cfg
    from envs.locomotion_env import CasbotLocomotionEnv
    from envs.sim import Simulation

    cfg = teacher_env_cfg()
    cfg.num_envs = num_envs
    cfg.terrain.num_levels = levels
    cfg.sim.graph_scope = scope
    if tile_blocks is not None:
        cfg.terrain.hfield_tile_blocks = tile_blocks
    env = CasbotLocomotionEnv(cfg, device)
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
    for _ in range(env.GRAPH_WARMUP_STEPS + 2):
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
        "graph_scope": env.graph_scope if (env._graphs or scope == "physics") else "eager",
        "requested_scope": scope,
        "hfield_tile_blocks": cfg.terrain.hfield_tile_blocks,
        "hfield_tiles": env.mjm.nhfield,
        "raw_physics_steps_per_s": raw,
        "env_steps_per_s": env_steps,
        "env_physics_steps_per_s": env_steps * dec,
        "env_over_raw": env_steps * dec / raw,
        "faults": int(env.fault_count),
        "overflow_bits": {k: v for k, v in env.overflow_bit_counts.items() if v},
    }
    return out, env


def check_graph(num_envs: int, device: str, levels: int, steps: int = 40) -> dict:
    """The captured step graphs (``env``, ``split``) give the same trajectory as the eager path.

    Randomization, noise and pushes off, the same small action sequence on every env; also after
    ``place_envs`` (eager work between replays). Returns ``{phase: {scope: max abs differences}}``
    against the eager path; ``eager_twin`` is a second eager env against the same reference: MuJoCo-
    Warp on a GPU is not bitwise repeatable (contact sums in atomics), so that row is the noise
    floor the graph rows are to be read against (it grows with ``steps``: contact dynamics amplify).
    """
    from cfg import teacher_env_cfg
    from envs.locomotion_env import CasbotLocomotionEnv

    scopes = ("env", "split", "eager_twin", "physics")  # physics = eager torch work, the reference
    envs = []
    for scope in scopes:
        cfg = teacher_env_cfg()
        cfg.num_envs, cfg.terrain.num_levels = num_envs, levels
        cfg.randomization.enabled = False
        cfg.observations.noise.enabled = False
        cfg.sim.graph_scope = "physics" if scope == "eager_twin" else scope
        envs.append(CasbotLocomotionEnv(cfg, device))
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
            res.append((obs, rew, dones, e.base_lin_vel.clone(), e.sim.qpos.clone()))
        o2, r2, d2, v2, q2 = res[-1]
        out[phase] = {}
        for scope, e, (o1, r1, d1, v1, q1) in zip(scopes[:-1], envs[:-1], res[:-1], strict=True):
            alive = ~(d1 | d2)
            out[phase][scope] = {
                "graph_captured": bool(e._graphs) or scope == "eager_twin",
                "done_fraction": float((d1 | d2).float().mean()),
                "max_abs_policy_obs": float((o1["policy"] - o2["policy"])[alive].abs().max()),
                "max_abs_critic_obs": float((o1["critic"] - o2["critic"])[alive].abs().max()),
                "max_abs_reward": float((r1 - r2)[alive].abs().max()),
                "max_abs_base_lin_vel_attr": float((v1 - v2)[alive].abs().max()),
                "max_abs_qpos": float((q1 - q2)[alive].abs().max()),
                "qpos_moved": float((q1 - e.default_qpos).abs().mean()),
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
}
"""Algorithm overrides a ``--student_variants`` / ``--teacher_variants`` name may combine with ``+``."""


def variant_overrides(name: str, student: bool) -> dict:
    out: dict = {}
    for part in name.split("+"):
        if part not in VARIANTS:
            raise SystemExit(f"bench.py: unknown variant {part!r} (known: {', '.join(VARIANTS)})")
        if part in ("gp_teacher", "graph") and not student:
            raise SystemExit(f"bench.py: {part} is a student (TMPStudent) variant")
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
    from cfg import student_env_cfg, teacher_env_cfg
    from cfg.agents import student_runner_cfg, teacher_runner_cfg
    from envs.locomotion_env import CasbotLocomotionEnv
    from tmp_rsl.runners import AtomicOnPolicyRunner, TMPRunner

    def key(who: str, variant: str, i: int) -> str:
        return who if i == 0 else f"{who}[{variant}]"

    out = {}
    cfg = teacher_env_cfg()
    cfg.num_envs, cfg.terrain.num_levels = num_envs, levels
    env = CasbotLocomotionEnv(cfg, device)
    spec = None
    for i, v in enumerate(teacher_variants):
        tcfg = runner_cfg(teacher_runner_cfg, v)
        tr = AtomicOnPolicyRunner(env, tcfg, log_dir=None, device=device)
        c, u = time_iteration(tr, env)
        k = key("teacher", v, i)
        out.update({f"{k}_collect_s": c, f"{k}_learn_s": u, f"{k}_iter_s": c + u})
        print(json.dumps({k: {"collect_s": c, "learn_s": u}}), flush=True)  # partial results survive a kill
        if profile_path and i == 0:
            profile_update(tr, env, profile_path, f"teacher iteration, {num_envs} envs")
        if spec is None:
            spec = {
                "actor": teacher_runner_cfg().to_dict()["actor"],
                "obs_groups": ["policy", "privileged"],
                "state_dict": tr.alg.get_policy().state_dict(),
                "path": None,
            }
        del tr
    del env
    cfg = student_env_cfg()
    cfg.num_envs, cfg.terrain.num_levels = num_envs, levels
    env = CasbotLocomotionEnv(cfg, device)
    for i, v in enumerate(student_variants):
        scfg = runner_cfg(student_runner_cfg, v)
        scfg["teacher"] = spec
        k = key("student", v, i)
        try:
            sr = TMPRunner(env, scfg, log_dir=None, device=device)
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

    from cfg import teacher_env_cfg
    from envs.locomotion_env import CasbotLocomotionEnv

    cfg = teacher_env_cfg()
    cfg.num_envs, cfg.terrain.num_levels = num_envs, levels
    cfg.sim.graph_scope = "physics"
    env = CasbotLocomotionEnv(cfg, device)
    a = torch.zeros(num_envs, env.num_actions, device=device)
    for _ in range(env.GRAPH_WARMUP_STEPS + 3):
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


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num_envs", type=int, nargs="+", default=[8])
    p.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--levels", type=int, default=20, help="terrain levels (20 = the full curriculum)")
    p.add_argument("--iterations", action="store_true", help="also time teacher and student PPO iterations")
    p.add_argument("--iter_envs", type=int, default=None, help="env count for the iteration timing")
    p.add_argument("--out", default=None, help="write results as JSON here")
    p.add_argument("--graph_scope", nargs="+", default=None, choices=["env", "split", "physics"])
    p.add_argument("--check_graph", action="store_true", help="compare the env-step graph with the eager path")
    p.add_argument("--profile", default=None, help="append torch.profiler tables of the iterations here")
    p.add_argument("--tf32", nargs="+", type=int, default=[1], help="TF32 matmuls for the iterations (1/0; both: 1 0)")
    p.add_argument(
        "--tile_blocks",
        type=int,
        nargs="+",
        default=None,
        help="heightfield tile sizes in blocks for the env rows (0 = one heightfield; default: the config's)",
    )
    p.add_argument("--profile_env", default=None, help="append the env step's time per phase (profiler) here")
    p.add_argument(
        "--teacher_variants", nargs="+", default=["default"], help=f"teacher iteration variants ({', '.join(VARIANTS)})"
    )
    p.add_argument(
        "--student_variants",
        nargs="+",
        default=["default"],
        help="student iteration variants, names joined by + (e.g. default gp_teacher bf16 gp_teacher+bf16)",
    )
    args = p.parse_args()
    cuda = args.device.startswith("cuda")
    name = torch.cuda.get_device_name(0) if cuda else "cpu"
    scopes = args.graph_scope or (["env", "physics"] if cuda else ["env"])
    result: dict = {"device": name}
    for v in [*args.teacher_variants, *args.student_variants]:
        variant_overrides(v, student=v in args.student_variants)  # fail before any work
    if args.profile_env:
        ph = profile_env(args.iter_envs or args.num_envs[-1], args.device, args.levels, args.profile_env)
        print(json.dumps({"env_phases_ms": ph}), flush=True)
        result["env_phases_ms"] = ph
    if args.check_graph and cuda:
        chk = check_graph(args.num_envs[0], args.device, args.levels)
        print(json.dumps({"check_graph": chk}), flush=True)
        result["check_graph"] = chk
    rows = []
    for n in args.num_envs:
        for scope in scopes:
            for tb in args.tile_blocks or [None]:
                r, env = bench_env(n, args.device, args.steps, args.levels, scope, tb)
                del env
                rows.append(r)
                print(json.dumps(r), flush=True)
    print(f"\ndevice: {name}, terrain levels: {args.levels}, decimation 4")
    print("| envs | graph | tiles | raw physics steps/s | env steps/s | physics steps/s in env | env/raw | faults |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['num_envs']} | {r['graph_scope']} | {r['hfield_tiles']} | {r['raw_physics_steps_per_s']:,.0f} |"
            f" {r['env_steps_per_s']:,.0f} | {r['env_physics_steps_per_s']:,.0f} | {r['env_over_raw']:.2f} |"
            f" {r['faults']} |"
        )
    result["env"] = rows
    if args.iterations:
        result["iterations"] = {}
        for tf32 in args.tf32:
            set_tf32(bool(tf32))
            prof = args.profile if tf32 == args.tf32[0] else None
            it = bench_iterations(
                args.iter_envs or args.num_envs[-1],
                args.device,
                args.levels,
                prof,
                tuple(args.teacher_variants),
                tuple(args.student_variants),
            )
            it["tf32"] = bool(tf32) and cuda
            print(json.dumps(it), flush=True)
            result["iterations"][f"tf32={tf32}"] = it
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
