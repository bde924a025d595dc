"""Throughput benchmark: raw physics vs full env step vs PPO iterations, at one or more env counts.

    python bench.py --num_envs 8 --device cpu                     # CPU smoke run
    python bench.py --num_envs 1024 4096 8192 16384 --iterations  # GPU table (+ teacher/student iteration)

Raw physics = the same model and terrain stepped by ``envs.sim.Simulation`` alone (same CUDA graph
of ``decimation`` substeps), so ``env / raw`` is the cost of everything the env adds. All numbers
of one call come from the same process and device.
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


def bench_env(num_envs: int, device: str, steps: int, levels: int) -> tuple[dict, object]:
    from cfg import teacher_env_cfg
    from envs.locomotion_env import CasbotLocomotionEnv
    from envs.sim import Simulation

    cfg = teacher_env_cfg()
    cfg.num_envs = num_envs
    cfg.terrain.num_levels = levels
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
    for _ in range(3):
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
        "raw_physics_steps_per_s": raw,
        "env_steps_per_s": env_steps,
        "env_physics_steps_per_s": env_steps * dec,
        "env_over_raw": env_steps * dec / raw,
        "faults": int(env.fault_count),
    }
    return out, env


def time_iteration(runner, env, n: int = 2) -> tuple[float, float]:
    """Mean (collect, learn) seconds of ``n`` PPO iterations (rsl-rl's loop, timed per phase)."""
    alg = runner.alg
    obs = env.get_observations()
    alg.train_mode()
    col, lrn = [], []
    for _ in range(n + 1):
        _sync(env.device.type)
        t0 = time.perf_counter()
        with torch.inference_mode():
            for _ in range(runner.cfg["num_steps_per_env"]):
                actions = alg.act(obs)
                obs, rew, dones, extras = env.step(actions)
                alg.process_env_step(obs, rew, dones, extras)
            alg.compute_returns(obs)
        _sync(env.device.type)
        t1 = time.perf_counter()
        alg.update()
        _sync(env.device.type)
        t2 = time.perf_counter()
        col.append(t1 - t0)
        lrn.append(t2 - t1)
    return sum(col[1:]) / n, sum(lrn[1:]) / n


def bench_iterations(num_envs: int, device: str, levels: int) -> dict:
    from cfg import student_env_cfg, teacher_env_cfg
    from cfg.agents import student_runner_cfg, teacher_runner_cfg
    from envs.locomotion_env import CasbotLocomotionEnv
    from tmp_rsl.runners import AtomicOnPolicyRunner, TMPRunner

    out = {}
    cfg = teacher_env_cfg()
    cfg.num_envs, cfg.terrain.num_levels = num_envs, levels
    env = CasbotLocomotionEnv(cfg, device)
    tr = AtomicOnPolicyRunner(env, teacher_runner_cfg().to_dict(), log_dir=None, device=device)
    c, u = time_iteration(tr, env)
    out.update(teacher_collect_s=c, teacher_learn_s=u, teacher_iter_s=c + u)
    spec = {
        "actor": teacher_runner_cfg().to_dict()["actor"],
        "obs_groups": ["policy", "privileged"],
        "state_dict": tr.alg.get_policy().state_dict(),
        "path": None,
    }
    del tr, env
    cfg = student_env_cfg()
    cfg.num_envs, cfg.terrain.num_levels = num_envs, levels
    env = CasbotLocomotionEnv(cfg, device)
    scfg = student_runner_cfg().to_dict()
    scfg["teacher"] = spec
    sr = TMPRunner(env, scfg, log_dir=None, device=device)
    c, u = time_iteration(sr, env)
    out.update(student_collect_s=c, student_learn_s=u, student_iter_s=c + u)
    out["student_over_teacher"] = out["student_iter_s"] / out["teacher_iter_s"]
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num_envs", type=int, nargs="+", default=[8])
    p.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--levels", type=int, default=20, help="terrain levels (20 = the full curriculum)")
    p.add_argument("--iterations", action="store_true", help="also time teacher and student PPO iterations")
    p.add_argument("--iter_envs", type=int, default=None, help="env count for the iteration timing")
    p.add_argument("--out", default=None, help="write results as JSON here")
    args = p.parse_args()
    name = torch.cuda.get_device_name(0) if args.device.startswith("cuda") else "cpu"
    rows = []
    for n in args.num_envs:
        r, env = bench_env(n, args.device, args.steps, args.levels)
        del env
        rows.append(r)
        print(json.dumps(r), flush=True)
    print(f"\ndevice: {name}, terrain levels: {args.levels}, decimation 4")
    print("| envs | raw physics steps/s | env steps/s | physics steps/s in env | env/raw |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['num_envs']} | {r['raw_physics_steps_per_s']:,.0f} | {r['env_steps_per_s']:,.0f} |"
            f" {r['env_physics_steps_per_s']:,.0f} | {r['env_over_raw']:.2f} |"
        )
    result = {"device": name, "env": rows}
    if args.iterations:
        it = bench_iterations(args.iter_envs or args.num_envs[-1], args.device, args.levels)
        print(json.dumps(it), flush=True)
        result["iterations"] = it
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
