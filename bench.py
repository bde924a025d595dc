"""Throughput benchmark: raw physics vs full env step vs PPO iterations, at one or more env counts.

    python bench.py --num_envs 8 --device cpu                     # CPU smoke run
    python bench.py --num_envs 1024 4096 8192 16384 --iterations  # GPU table (+ teacher/student iteration)
    python bench.py --num_envs 4096 --check_graph --profile prof.txt  # graph == eager, profiler tables

Raw physics = the same model and terrain stepped by ``envs.sim.Simulation`` alone (same CUDA graph
of ``decimation`` substeps), so ``env / raw`` is the cost of everything the env adds. On CUDA each
env count is measured with the whole env step in one CUDA graph (``graph_scope=env``, the default)
and with only the physics captured (``graph_scope=physics``: the torch work launched eagerly around
the physics graph) unless ``--graph_scope`` narrows it. All numbers of one call come from the same process and device.
The measurements are ``runs.benchmark``; this script parses the flags and prints the table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from runs import RunError
from runs.benchmark import VARIANTS, bench_env, bench_iterations, check_graph, profile_env, variant_overrides
from runs.training import set_tf32


def main() -> int:
    """Parse the flags, run the measurements, print the table (and write ``--out``)."""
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
    try:
        for v in [*args.teacher_variants, *args.student_variants]:
            variant_overrides(v, student=v in args.student_variants)  # fail before any work
    except RunError as e:
        raise SystemExit(f"bench.py: {e}") from e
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
