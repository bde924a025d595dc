"""The paper's comparison (III.B, Figs. 4-6): terrain-level curves, tracking error and cost of transport.

    python evaluate.py --run tmp=logs/casbot_student/s0 --run tmp=logs/casbot_student/s1 \\
                       --run ts=logs/casbot_ts_student/s0 --run roa=logs/casbot_roa/s0 --out results/eval
    python evaluate.py --run logs/casbot_student/s0 --run logs/casbot_baseline/s0   # method from the task

Each ``--run [METHOD=]PATH`` is one trained run (a run folder or a checkpoint file; several runs of
one method are its seeds; ``--seeds 0 1 2`` expands ``{seed}`` in a PATH, e.g.
``--run tmp=logs/casbot_student/s{seed}``). Per run:

- **terrain level**: the mean terrain level of all agents per iteration, read from the run's
  TensorBoard log (``/terrain/level``); mean +- std over the method's runs, one PNG (Fig. 4);
- **tracking error** ``||CMD_xy - v_xy||`` and **cost of transport** ``E / (m g d)``: ``--num_envs``
  robots (10240 on CUDA, 8 on the CPU), on the paper's terrain for every run (5 cm steps,
  obstacles and rough noise from level 0 on, whatever ramps the run trained on), spread uniformly
  over the 4 evaluation terrain types
  (discrete obstacles, rough slopes, slopes, stairs; ``--split_types`` reports slopes and stairs
  up and down apart, 6 types) and over ``--levels`` (default: every level),
  linear velocity commands uniform in [-1.5, 1.5] m/s (vx and vy, no yaw; ``--command_range R``
  for [-R, R]), the training-time
  randomization and noise (``--set env.KEY=VALUE`` changes any other env setting for every run,
  e.g. ``--set env.randomization.push_robots=false``), ``--steps`` control steps (one 20 s
  episode on CUDA). Robots that
  fall are respawned on their block with a new command; the step of a fall does not count. A world
  whose physics diverged (``faults_per_robot`` in ``results.json``) is respawned the same way but
  is not counted as a fall.

Writes ``results.json``, ``table.md`` (methods side by side, mean +- std over runs, and the change
of TMP relative to TS and ROA in %; per terrain type tracking error, cost of transport and the
falls per robot in the rollout; ``results.json`` also splits each run's falls by cause, see
``envs.locomotion_env.TERMINATION_CAUSES``) and ``terrain_level.png``, ``tracking_error.png``, ``cot.png``.
The same checkpoints and ``--seed`` give the same numbers.

    python evaluate.py --run resources/teachers/casbot_teacher --held 0.5 1.0 1.5   # gait health

``--held VX [VX ...]`` rolls out each run on the nominal robot (no randomization, no pushes) at
level 0 of the paper's terrain under each held forward command and reports the gait health of
``envs.mdp.metrics.held_command_health`` (speed along the command over the command, share of
torques at their limit, p50/p90 foot contact force over body weight, action rate, falls per robot)
over ``--steps`` control steps (default 300, the first 50 not counted) of ``--num_envs`` robots
(default 64): ``held.json`` and ``held.md`` in ``--out``.

    python evaluate.py --from_results results/eval/results.json            # redraw table and plots
    python evaluate.py --from_results a/results.json --from_results b/results.json --out results/ab

``--from_results`` rolls nothing out: it redraws ``table.md`` and the PNGs from earlier
``results.json`` files, merging their runs by method (seeds evaluated in different calls or on
different machines), when all rollouts share one setting (``runs.report.ROLLOUT_SETTING``, seed,
terrain types). The work is ``runs.evaluation`` (the rollouts) and ``runs.report`` (curves, table,
plots); this script parses the flags and writes the files.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from runs import RunError
from runs.evaluation import (
    COMMAND_RANGE,
    HELD_STEPS,
    check_rollout_counts,
    check_sets,
    evaluate_run,
    expand_seeds,
    held_health,
    held_table,
    parse_runs,
)
from runs.report import (
    aggregate,
    final_level,
    load_results,
    terrain_level_curve,
    write_report,
    write_results,
    write_training_curves,
)

ROOT = Path(__file__).resolve().parent


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--run", action="append", default=[], metavar="[METHOD=]PATH")
    p.add_argument(
        "--from_results",
        action="append",
        default=[],
        metavar="RESULTS_JSON",
        help="no rollouts: redraw table.md and the plots from earlier results.json files (repeatable: "
        "their runs are merged by method; the rollouts must share one setting)",
    )
    p.add_argument(
        "--seeds",
        nargs="+",
        default=None,
        help="expand '{seed}' in every --run PATH once per seed (e.g. --run tmp=logs/casbot_student/s{seed})",
    )
    p.add_argument("--out", default=None, help="default results/eval; with one --from_results, that file's folder")
    p.add_argument("--num_envs", type=int, default=None)
    p.add_argument("--steps", type=int, default=None)
    p.add_argument("--levels", type=int, nargs="+", default=None, help="terrain levels to spread robots over")
    p.add_argument(
        "--command_range",
        type=float,
        default=COMMAND_RANGE,
        help=f"vx and vy commands uniform in [-R, R] m/s (default {COMMAND_RANGE}, the paper's)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="env.KEY=VALUE",
        help="change an env setting for every run's rollout, after the run's own (repeatable), "
        "e.g. env.randomization.push_robots=false",
    )
    p.add_argument(
        "--split_types",
        action="store_true",
        help="report slopes and stairs up and down apart (6 terrain types instead of the paper's 4)",
    )
    p.add_argument("--device", default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--teacher", default=None, help="student runs: teacher run/checkpoint if moved")
    p.add_argument("--no_rollout", action="store_true", help="curves from the logs only, no rollouts")
    p.add_argument(
        "--training_curves",
        action="store_true",
        help="also plot terrain level, episode length, tracking reward and total reward of every run",
    )
    p.add_argument(
        "--held",
        type=float,
        nargs="+",
        default=None,
        metavar="VX",
        help="gait health on the nominal robot at level 0 under these held forward commands [m/s] instead",
    )
    p.add_argument("--log_root", default=str(ROOT / "logs"))
    return p.parse_args(argv)


def held(runs: list[tuple[str, str, Path]], args: argparse.Namespace, out: Path) -> int:
    """``--held``: ``held.json`` (one record per run and command) and ``held.md``; prints the table."""
    rows = held_health(
        runs,
        args.held,
        num_envs=args.num_envs or 64,
        steps=args.steps or HELD_STEPS,
        seed=args.seed,
        device=args.device,
        sets=args.set,
        teacher=args.teacher,
        log_root=args.log_root,
    )
    lines = held_table(rows)
    out.mkdir(parents=True, exist_ok=True)  # after the rollouts: a run that fails writes nothing
    (out / "held.json").write_text(json.dumps({"args": vars(args), "rows": rows}, indent=2))
    (out / "held.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


def redraw(args: argparse.Namespace) -> int:
    """``--from_results``: table and plots from earlier ``results.json`` files, no rollouts.

    Writes ``table.md``, the PNGs and ``results.json`` (the merged runs and their aggregate) into
    ``--out``; an input ``results.json`` is never rewritten (redrawn in place, one file keeps its own)."""
    rollout_flags = (args.seeds, args.set, args.training_curves, args.no_rollout, args.split_types, args.teacher)
    if any(rollout_flags) or any(x is not None for x in (args.num_envs, args.steps, args.levels, args.device)):
        raise RunError("--from_results takes only --out (the rollouts' settings are in the files)")
    results, seed = load_results(args.from_results)
    out = Path(args.out) if args.out else Path(args.from_results[0]).parent
    inputs = {Path(f).resolve() for f in args.from_results}
    in_place = (out / "results.json").resolve() in inputs
    if in_place and len(inputs) > 1:
        raise RunError(f"--from_results: merging would overwrite the input {out / 'results.json'}; give another --out")
    out.mkdir(parents=True, exist_ok=True)
    agg = aggregate(results)
    if not in_place:
        write_results(out, {**vars(args), "seed": seed}, results, agg)
    write_report(results, agg, out)
    return 0


def evaluate_runs(runs: list[tuple[str, str, Path]], args: argparse.Namespace) -> dict[str, list[dict]]:
    """Every run's record by method: its terrain-level curve and, unless ``--no_rollout``, its rollout."""
    results: dict[str, list[dict]] = {}
    for method, task, path in runs:
        run_dir = path.parent if path.is_file() else path
        it, lv = terrain_level_curve(run_dir)
        r = {"run": str(path), "task": task, "curve_it": it, "curve_level": lv, "final_level": final_level(lv)}
        if not args.no_rollout:
            r.update(
                evaluate_run(
                    task,
                    path,
                    num_envs=args.num_envs,
                    steps=args.steps,
                    levels=args.levels,
                    command_range=args.command_range,
                    sets=args.set,
                    split_types=args.split_types,
                    device=args.device,
                    seed=args.seed,
                    log_root=args.log_root,
                    teacher=args.teacher,
                )
            )
            print(f"{method}: {path}: " + json.dumps({g: v for g, v in r["terrain"].items()}), flush=True)
        results.setdefault(method, []).append(r)
    return results


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        if bool(args.run) == bool(args.from_results):
            raise RunError("give either --run (evaluate checkpoints) or --from_results (redraw earlier results)")
        if args.from_results:
            return redraw(args)
        check_rollout_counts(args.num_envs, args.steps, args.held is not None)
        runs = parse_runs(expand_seeds(args.run, args.seeds))
        args.set = check_sets(args.set, [task for _, task, _ in runs])
        out = Path(args.out or ROOT / "results" / "eval")
        if args.held is not None:
            return held(runs, args, out)
        results = evaluate_runs(runs, args)
    except RunError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    agg = aggregate(results)
    out.mkdir(parents=True, exist_ok=True)
    write_results(out, vars(args), results, agg)
    write_report(results, agg, out)
    if args.training_curves:
        labelled = [(f"{m}: {Path(r['run']).name}", Path(r["run"])) for m, rs in results.items() for r in rs]
        labelled = [(k, p.parent if p.is_file() else p) for k, p in labelled]
        print(f"wrote {write_training_curves(labelled, out / 'training_curves.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
