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
  robots (10240 on CUDA, 8 on the CPU) spread uniformly over the 4 evaluation terrain types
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
terrain level 0 under each held forward command and reports the gait health of
``envs.mdp.metrics.held_command_health`` (speed along the command over the command, share of
torques at their limit, p50/p90 foot contact force over body weight, action rate, falls per robot)
over ``--steps`` control steps (default 300, the first 50 not counted) of ``--num_envs`` robots
(default 64): ``held.json`` and ``held.md`` in ``--out``.

    python evaluate.py --from_results results/eval/results.json            # redraw table and plots
    python evaluate.py --from_results a/results.json --from_results b/results.json --out results/ab

``--from_results`` rolls nothing out: it redraws ``table.md`` and the PNGs from earlier
``results.json`` files, merging their runs by method (seeds evaluated in different calls or on
different machines), when all rollouts share one setting (``ROLLOUT_SETTING``, seed, terrain types).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

METHOD_ORDER = ("tmp", "ts", "roa", "baseline", "oracle", "teacher", "ts_teacher")
METRICS = ("tracking_error", "cot")
PER_ROBOT = ("falls_per_robot", "faults_per_robot")
"""Counts per robot over the rollout, aggregated beside ``METRICS``: falls, and physics faults."""
TABLE_ROWS = (
    ("tracking_error", "tracking error [m/s]"),
    ("cot", "cost of transport"),
    ("falls_per_robot", "falls per robot"),
)
"""``table.md`` rows per terrain type: the paper's two metrics, then the falls per robot in the rollout."""
COMMAND_RANGE = 1.5
"""The paper's evaluation commands: vx and vy uniform in [-1.5, 1.5] m/s (``--command_range``)."""
EVAL_OWNED = {
    "env.num_envs": "--num_envs",
    "env.seed": "--seed",
    "env.commands.init_lin_vel": "--command_range",
    "env.commands.init_yaw": "evaluation commands have no yaw",
    "env.commands.curriculum": "evaluation keeps its commands",
    "env.commands.resample_time_s": "evaluation keeps its commands",
    "env.terrain.curriculum": "--levels",
}
"""Env keys that evaluate.py sets itself, and where to change them instead (``--set`` refuses them)."""


class EvalError(Exception):
    pass


def parse_args(argv=None):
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


HELD_COLUMNS = ("speed_ratio", "speed", "torque_at_limit", "foot_force_p50", "foot_force_p90", "action_rate", "falls")


def held_health(runs: list[tuple[str, str, Path]], args: argparse.Namespace, out: Path) -> int:
    """``--held``: each run on the nominal robot at level 0 under each held forward command;
    writes ``held.json`` (one record per run and command) and ``held.md``, prints the table."""
    from envs.mdp.metrics import held_command_health
    from play import PlayError, load_run, place

    nominal = ["env.randomization.enabled=false", "env.randomization.push_robots=false"]
    rows, lines = [], ["| run | vx [m/s] | " + " | ".join(HELD_COLUMNS) + " |", "|---" * (len(HELD_COLUMNS) + 2) + "|"]
    for method, task, path in runs:
        for vx in args.held:
            ns = argparse.Namespace(
                task=task, load_run=str(path), checkpoint=None, log_root=args.log_root, device=args.device,
                num_envs=args.num_envs or 64, seed=args.seed, command=[vx, 0.0, 0.0], teacher=args.teacher,
                set=nominal + list(args.set), terrain="any", level=0,
            )  # fmt: skip
            try:
                env, runner, ckpt, _ = load_run(ns)
                place(env, ns)
            except PlayError as e:
                raise EvalError(str(e)) from e
            h = held_command_health(
                env, runner.get_inference_policy(device=env.device), (vx, 0.0, 0.0), args.steps or 300
            )
            env.close()
            rows.append({"method": method, "run": str(path), "checkpoint": ckpt.name, "vx": vx, **h})
            lines.append(f"| {method} | {vx:g} | " + " | ".join(f"{h[k]:.3f}" for k in HELD_COLUMNS) + " |")
    (out / "held.json").write_text(json.dumps({"args": vars(args), "rows": rows}, indent=2))
    (out / "held.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


# ---------------------------------------------------------------------- runs
def expand_seeds(specs: list[str], seeds: list[str] | None) -> list[str]:
    """``PATH`` with ``{seed}`` becomes one spec per seed; specs without it stay as they are."""
    if not seeds:
        bad = [s for s in specs if "{seed}" in s]
        if bad:
            raise EvalError(f"--run {bad[0]} has '{{seed}}' but no --seeds were given")
        return list(specs)
    return [s.replace("{seed}", str(k)) for s in specs for k in (seeds if "{seed}" in s else [None])]


def parse_runs(specs: list[str]) -> list[tuple[str, str, Path]]:
    """``[METHOD=]PATH`` -> ``[(method, task, run_dir)]``; the task comes from the run's config.json."""
    from cfg import TASKS

    out = []
    for spec in specs:
        method, _, path = spec.rpartition("=")
        p = Path(path)
        run_dir = p.parent if p.is_file() else p
        cfg_file = run_dir / "config.json"
        if not cfg_file.is_file():
            raise EvalError(f"--run {spec}: {run_dir} is not a run folder (no config.json)")
        try:
            task = json.loads(cfg_file.read_text())["task"]
        except (json.JSONDecodeError, KeyError) as e:
            raise EvalError(f"--run {spec}: unreadable {cfg_file}: {e}") from e
        if task not in TASKS:
            raise EvalError(f"--run {spec}: run of unknown task {task!r}")
        out.append((method or TASKS[task].method or task, task, p))
    return out


# ---------------------------------------------------------------------- placement
def eval_placement(env, levels: list[int], groups: dict | None = None):
    """Spread the envs uniformly over ``groups`` x ``levels``.

    ``groups`` maps a name to its terrain types (``envs.terrain.EVAL_GROUPS``, the paper's 4, when
    None; ``SPLIT_GROUPS`` has the up and down halves apart). With ``G`` groups, env ``i`` goes to
    group ``i % G``, to the group's columns in turn, and to ``levels[(i // G) % len(levels)]``.
    Returns ``(levels (N,), cols (N,), group (N,), group_names)``.
    """
    import torch

    from envs.terrain import EVAL_GROUPS

    groups = EVAL_GROUPS if groups is None else groups
    dev, n = env.device, env.num_envs
    names = list(groups)
    types = env.tterrain.types
    group_cols = []
    for name in names:
        cols = torch.cat([(types == int(t)).nonzero().flatten() for t in groups[name]])
        if cols.numel() == 0:
            raise EvalError(f"the terrain grid has no column of evaluation type {name!r}")
        group_cols.append(cols.sort().values)
    i = torch.arange(n, device=dev)
    group = i % len(names)
    k = i // len(names)
    cols = torch.empty(n, dtype=torch.long, device=dev)
    for g, gc in enumerate(group_cols):
        m = group == g
        cols[m] = gc[k[m] % gc.numel()]
    lv = torch.as_tensor(levels, dtype=torch.long, device=dev)
    return lv[k % lv.numel()], cols, group, names


def evaluate_rollout(
    env, policy, steps: int, levels: list[int], command_range: float = COMMAND_RANGE, groups: dict | None = None
) -> dict:
    """Tracking error, CoT and falls per evaluation terrain type (see the module docstring);
    ``groups`` as in ``eval_placement``."""
    import torch

    from envs.locomotion_env import TERMINATION_CAUSES
    from envs.mdp.metrics import RolloutMetrics

    env.cmd_lin_range.fill_(command_range)
    env.cmd_yaw_range.fill_(0.0)
    lv, cols, group, names = eval_placement(env, levels, groups)
    env.place_envs(lv, cols)
    u = torch.rand(env.num_envs, 2, device=env.device) * 2.0 - 1.0
    env.commands.copy_(torch.cat([u * command_range, torch.zeros_like(u[:, :1])], dim=-1))
    obs = env.get_observations()
    acc = RolloutMetrics(env.num_envs, env.device, TERMINATION_CAUSES)
    for _ in range(steps):
        with torch.inference_mode():
            actions = policy(obs)
        cmd = env.commands[:, :2].clone()
        obs, _, dones, extras = env.step(actions)
        acc.add(
            cmd,
            env.base_lin_vel[:, :2],
            env.torques,
            env.dof_vel,
            env.total_mass,
            env.dt,
            valid=~dones,
            fell=env.terminated,
            causes=env.termination_causes,
            faults=dones & ~extras["time_outs"] & ~env.terminated,
        )
    return acc.reduce(group, names)


def check_sets(items: list[str], tasks: list[str]) -> list[str]:
    """``--set`` items checked against each task's env config before any rollout; canonical form.

    Only ``env.`` keys, none of ``EVAL_OWNED``; a key or value the config refuses raises ``EvalError``.
    This checks keys and types, which a run's record shares with its task's config; ``play.load_run``
    then applies the items on top of each run's recorded env.
    """
    from cfg import get_task
    from cfg.overrides import OverrideError, apply_overrides, parse_item

    for item in items:
        try:
            key = parse_item(item)[0]
        except OverrideError as e:
            raise EvalError(str(e)) from e
        if not key.startswith("env."):
            raise EvalError(f"--set {key}: evaluate.py changes env settings only (keys start with env.)")
        if key in EVAL_OWNED:
            raise EvalError(f"--set {key}: evaluate.py sets it itself ({EVAL_OWNED[key]})")
    done: list[str] = []
    for task in dict.fromkeys(tasks):
        try:
            done = apply_overrides({"env": get_task(task).env_cfg()}, items)
        except OverrideError as e:
            raise EvalError(str(e)) from e
    return done


def eval_env_overrides(num_envs: int, seed: int, command_range: float = COMMAND_RANGE):
    """The env edits of an evaluation rollout (``play.load_run``'s ``env_overrides``; ``--set`` items
    reach ``load_run`` as ``args.set`` and never touch ``EVAL_OWNED`` keys, so the order is free)."""

    def apply(cfg) -> None:
        cfg.num_envs = num_envs
        cfg.seed = seed
        cfg.terrain.curriculum = False
        cfg.commands.curriculum = False
        cfg.commands.resample_time_s = 1e9
        cfg.commands.init_lin_vel = command_range
        cfg.commands.init_yaw = 0.0

    return apply


def add_rollout_args(p: argparse.ArgumentParser) -> None:
    """The arguments of a diagnostic script over evaluate.py's rollout of one run
    (``docs/scripts/falls_by_command.py``, ``docs/scripts/footholds.py``)."""
    p.add_argument("run", help="run folder, checkpoint file or teacher pack (with its config.json)")
    p.add_argument("--levels", type=int, nargs="+", default=[0])
    p.add_argument("--num_envs", type=int, default=768)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--command_range", type=float, default=COMMAND_RANGE)
    p.add_argument("--set", action="append", default=[], metavar="env.KEY=VALUE")
    p.add_argument("--device", default="cpu")
    p.add_argument("--seed", type=int, default=0)


def rollout_from_args(p: argparse.ArgumentParser, argv=None):
    """``(args, env, policy)`` for evaluate.py's rollout of the run that ``p`` (with
    ``add_rollout_args``) parses from ``argv``, the task its config.json names; on bad input it
    prints one ``error:`` line and returns None (the script exits 2)."""
    a = p.parse_args(argv)
    try:
        return (a, *_rollout_policy(a))
    except EvalError as e:
        print(f"error: {e}", file=sys.stderr)
        return None


def _rollout_policy(a: argparse.Namespace):
    ((_, task, _),) = parse_runs([a.run])
    env, runner, _ = load_for_rollout(
        task, a.run, a.num_envs, a.seed, a.command_range, a.device, check_sets(a.set, [task])
    )
    return env, runner.get_inference_policy(device=env.device)


def load_for_rollout(
    task: str,
    run,
    num_envs: int,
    seed: int,
    command_range: float,
    device: str | None,
    sets: list[str],
    log_root: str = str(ROOT / "logs"),
    teacher: str | None = None,
):
    """``(env, runner, checkpoint)`` of ``play.load_run`` for an evaluation rollout of ``run``
    (``eval_env_overrides`` plus the ``--set`` items); a bad run or command range raises ``EvalError``."""
    from play import PlayError, load_run

    if not command_range > 0:
        raise EvalError(f"--command_range must be > 0 m/s, got {command_range}")
    ns = argparse.Namespace(
        task=task,
        load_run=str(run),
        checkpoint=None,
        log_root=log_root,
        device=device,
        num_envs=num_envs,
        seed=seed,
        command=None,
        teacher=teacher,
        set=list(sets),
    )
    try:
        env, runner, ckpt, _ = load_run(ns, eval_env_overrides(num_envs, seed, command_range))
    except PlayError as e:
        raise EvalError(str(e)) from e
    return env, runner, ckpt


ROLLOUT_SETTING = ("num_envs", "steps", "levels", "command_range", "overrides", "split_types")
"""A run record's rollout setting: ``--from_results`` merges only records that share it (and ``--seed``)."""


def load_results(paths: list[str]) -> tuple[dict[str, list[dict]], int]:
    """``results.json`` files -> ``({method: [run record]}, seed)``, merged in the order given (the
    seed of the first file: rollouts of different seeds are refused).

    Raises ``EvalError`` for a missing or unreadable file, and for rollouts made under different
    settings (``ROLLOUT_SETTING``, the seed, the terrain types), whose numbers share no table."""
    merged: dict[str, list[dict]] = {}
    settings: dict[tuple, str] = {}
    seeds = []
    for name in paths:
        f = Path(name)
        try:
            data = json.loads(f.read_text())
            runs, seed = data["runs"], data["args"]["seed"]
            seeds.append(seed)
            if not isinstance(runs, dict) or not all(isinstance(v, list) for v in runs.values()):
                raise TypeError("'runs' is not {method: [run, ...]}")
            for method, recs in runs.items():
                for r in recs:
                    missing = [k for k in ("final_level", "curve_it", "curve_level") if k not in r]
                    if missing:
                        raise KeyError(f"run record of {method!r} lacks {missing}")
                    if "terrain" in r:
                        key = (seed, *(json.dumps(r.get(k)) for k in ROLLOUT_SETTING), tuple(r["terrain"]))
                        settings.setdefault(key, f"{f}: {method} {r.get('run')}")
                    merged.setdefault(method, []).append(r)
        except FileNotFoundError as e:
            raise EvalError(f"--from_results {name}: no such file") from e
        except (OSError, json.JSONDecodeError, KeyError, TypeError) as e:
            raise EvalError(f"--from_results {name}: not an evaluate.py results.json ({type(e).__name__}: {e})") from e
    if len(settings) > 1:
        a, b = list(settings.values())[:2]
        raise EvalError(
            f"--from_results: rollouts under different settings ({', '.join(ROLLOUT_SETTING)}, seed or "
            f"terrain types) cannot share one table: {a} vs {b}"
        )
    if not merged:
        raise EvalError("--from_results: the files hold no runs")
    return merged, seeds[0]


def evaluate_run(task: str, path: Path, args) -> dict:
    device_is_cuda = _cuda(args.device)
    n = args.num_envs or (10240 if device_is_cuda else 8)
    env, runner, ckpt = load_for_rollout(
        task, path, n, args.seed, args.command_range, args.device, args.set, args.log_root, args.teacher
    )
    levels = args.levels if args.levels is not None else list(range(env.cfg.terrain.num_levels))
    bad = [lv for lv in levels if not 0 <= lv < env.cfg.terrain.num_levels]
    if bad:
        raise EvalError(f"--levels {bad} outside the run's terrain [0, {env.cfg.terrain.num_levels - 1}]")
    steps = args.steps or (env.max_episode_length if device_is_cuda else 20)
    policy = runner.get_inference_policy(device=env.device)
    from envs.terrain import EVAL_GROUPS, SPLIT_GROUPS

    groups = SPLIT_GROUPS if args.split_types else EVAL_GROUPS
    res = evaluate_rollout(env, policy, steps, levels, args.command_range, groups)
    return {
        "checkpoint": str(ckpt),
        "num_envs": n,
        "steps": steps,
        "levels": levels,
        "command_range": args.command_range,
        "overrides": list(args.set),
        "split_types": bool(args.split_types),
        "terrain": res,
    }


def _cuda(device: str | None) -> bool:
    import torch

    return (device or ("cuda" if torch.cuda.is_available() else "cpu")).startswith("cuda")


# ---------------------------------------------------------------------- terrain-level curves
def scalar_curve(run_dir: Path, tag: str) -> tuple[list[int], list[float]]:
    """``(iterations, values)`` of a TensorBoard scalar over all event files of a run (empty if absent).

    A resumed run writes a new event file; later files win where iterations repeat.
    """
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    points: dict[int, float] = {}
    for f in sorted(run_dir.glob("events.out.tfevents.*"), key=lambda p: p.stat().st_mtime):
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags().get("scalars", []):
            points.update({e.step: float(e.value) for e in acc.Scalars(tag)})
    steps = sorted(points)
    return steps, [points[k] for k in steps]


def terrain_level_curve(run_dir: Path, tag: str = "/terrain/level") -> tuple[list[int], list[float]]:
    """``(iterations, mean terrain level of all agents)`` from a run's TensorBoard events."""
    return scalar_curve(run_dir, tag)


TRAINING_CURVES = (
    ("/terrain/level", "mean terrain level"),
    ("Train/mean_episode_length", "mean episode length [steps]"),
    ("/rew/tracking_lin_vel", "tracking_lin_vel reward [1/s]"),
    ("Train/mean_reward", "mean episode return"),
)


def write_training_curves(runs: list[tuple[str, Path]], path: Path) -> Path:
    """2x2 PNG of the main training curves of every ``(label, run_dir)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    for ax, (tag, label) in zip(axes.flat, TRAINING_CURVES, strict=True):
        for name, run_dir in runs:
            it, v = scalar_curve(run_dir, tag)
            if it:
                ax.plot(it, v, label=name)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def final_level(values: list[float], frac: float = 0.1) -> float:
    """Mean of the last ``frac`` of a curve (at least one point)."""
    if not values:
        return float("nan")
    k = max(1, int(round(len(values) * frac)))
    return sum(values[-k:]) / k


# ---------------------------------------------------------------------- aggregation and output
def mean_std(xs: list[float]) -> tuple[float, float]:
    xs = [x for x in xs if not math.isnan(x)]
    if not xs:
        return float("nan"), float("nan")
    m = sum(xs) / len(xs)
    return m, math.sqrt(sum((x - m) ** 2 for x in xs) / len(xs))


def relative_change(a: float, b: float) -> float:
    """``(a - b) / b`` in % (``nan`` when undefined)."""
    if math.isnan(a) or math.isnan(b) or b == 0:
        return float("nan")
    return 100.0 * (a - b) / abs(b)


def aggregate(results: dict[str, list[dict]]) -> dict:
    """Per method: mean/std over runs of the final terrain level and of each metric per terrain type."""
    agg = {}
    for method, runs in results.items():
        entry = {"runs": len(runs), "final_level": mean_std([r["final_level"] for r in runs])}
        rolled = [r for r in runs if "terrain" in r]
        if rolled:
            for g in rolled[0]["terrain"]:
                entry[g] = {k: mean_std([r["terrain"][g][k] for r in rolled]) for k in (*METRICS, *PER_ROBOT)}
        agg[method] = entry
    return agg


def _fmt(ms: tuple[float, float], digits: int = 3) -> str:
    m, s = ms
    return "n/a" if math.isnan(m) else f"{m:.{digits}f} ± {s:.{digits}f}"


def _pct(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{x:+.1f}"


def write_table(agg: dict, path: Path) -> str:
    methods = [m for m in METHOD_ORDER if m in agg] + [m for m in agg if m not in METHOD_ORDER]
    refs = [r for r in ("ts", "roa") if r in agg and "tmp" in agg]
    head = "| metric | terrain | " + " | ".join(methods) + "".join(f" | TMP vs {r.upper()} (%)" for r in refs) + " |"
    lines = [head, "|" + "---|" * (2 + len(methods) + len(refs))]
    row = ["final terrain level", "all"] + [_fmt(agg[m]["final_level"], 2) for m in methods]
    row += [_pct(relative_change(agg["tmp"]["final_level"][0], agg[r]["final_level"][0])) for r in refs]
    lines.append("| " + " | ".join(row) + " |")
    groups = [g for g in agg[methods[0]] if isinstance(agg[methods[0]][g], dict)]
    for metric, label in TABLE_ROWS:
        for g in groups:
            row = [label, g] + [_fmt(agg[m][g][metric]) if g in agg[m] else "n/a" for m in methods]
            row += [_pct(relative_change(agg["tmp"][g][metric][0], agg[r][g][metric][0])) for r in refs]
            lines.append("| " + " | ".join(row) + " |")
    text = "\n".join(lines) + "\n"
    path.write_text(text)
    return text


def write_plots(results: dict[str, list[dict]], agg: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    methods = [m for m in METHOD_ORDER if m in agg] + [m for m in agg if m not in METHOD_ORDER]
    written = []
    fig, ax = plt.subplots(figsize=(7, 4))
    for m in methods:
        curves = [(r["curve_it"], r["curve_level"]) for r in results[m] if r["curve_it"]]
        if not curves:
            continue
        n = min(len(c[0]) for c in curves)
        it = np.asarray(curves[0][0][:n])
        v = np.asarray([c[1][:n] for c in curves])
        mu, sd = v.mean(0), v.std(0)
        ax.plot(it, mu, label=f"{m} ({len(curves)} run{'s' if len(curves) > 1 else ''})")
        ax.fill_between(it, mu - sd, mu + sd, alpha=0.2)
    ax.set_xlabel("iteration")
    ax.set_ylabel("mean terrain level")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    written.append(out / "terrain_level.png")
    fig.savefig(written[-1], dpi=120)
    plt.close(fig)

    groups = [g for g in agg[methods[0]] if isinstance(agg[methods[0]][g], dict)]
    if groups:
        for metric, label in (("tracking_error", "tracking error [m/s]"), ("cot", "cost of transport")):
            fig, ax = plt.subplots(figsize=(7, 4))
            width = 0.8 / len(methods)
            x = np.arange(len(groups))
            for i, m in enumerate(methods):
                mu = [agg[m][g][metric][0] if g in agg[m] else np.nan for g in groups]
                sd = [agg[m][g][metric][1] if g in agg[m] else 0.0 for g in groups]
                ax.bar(x + (i - (len(methods) - 1) / 2) * width, mu, width, yerr=sd, capsize=3, label=m)
            ax.set_xticks(x, groups)
            ax.set_ylabel(label)
            ax.legend()
            ax.grid(axis="y", alpha=0.3)
            fig.tight_layout()
            written.append(out / f"{metric}.png")
            fig.savefig(written[-1], dpi=120)
            plt.close(fig)
    return written


def write_report(results: dict[str, list[dict]], agg: dict, out: Path) -> None:
    """``table.md`` (printed) and the PNGs of ``write_plots`` into ``out``."""
    print(write_table(agg, out / "table.md"))
    for p in write_plots(results, agg, out):
        print(f"wrote {p}")


def redraw(args: argparse.Namespace) -> int:
    """``--from_results``: table and plots from earlier ``results.json`` files, no rollouts.

    Writes ``table.md``, the PNGs and ``results.json`` (the merged runs and their aggregate) into
    ``--out``; an input ``results.json`` is never rewritten (redrawn in place, one file keeps its own)."""
    rollout_flags = (args.seeds, args.set, args.training_curves, args.no_rollout, args.split_types, args.teacher)
    if any(rollout_flags) or any(x is not None for x in (args.num_envs, args.steps, args.levels, args.device)):
        raise EvalError("--from_results takes only --out (the rollouts' settings are in the files)")
    results, seed = load_results(args.from_results)
    out = Path(args.out) if args.out else Path(args.from_results[0]).parent
    dest = out / "results.json"
    inputs = {Path(f).resolve() for f in args.from_results}
    in_place = dest.resolve() in inputs
    if in_place and len(inputs) > 1:
        raise EvalError(f"--from_results: merging would overwrite the input {dest}; give another --out")
    out.mkdir(parents=True, exist_ok=True)
    agg = aggregate(results)
    if not in_place:
        dest.write_text(json.dumps({"args": {**vars(args), "seed": seed}, "runs": results, "aggregate": agg}, indent=2))
    write_report(results, agg, out)
    return 0


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        if bool(args.run) == bool(args.from_results):
            raise EvalError("give either --run (evaluate checkpoints) or --from_results (redraw earlier results)")
        if args.from_results:
            return redraw(args)
        runs = parse_runs(expand_seeds(args.run, args.seeds))
        args.set = check_sets(args.set, [task for _, task, _ in runs])
        out = Path(args.out or ROOT / "results" / "eval")
        out.mkdir(parents=True, exist_ok=True)
        if args.held is not None:
            return held_health(runs, args, out)
        results: dict[str, list[dict]] = {}
        for method, task, path in runs:
            run_dir = path.parent if path.is_file() else path
            it, lv = terrain_level_curve(run_dir)
            r = {"run": str(path), "task": task, "curve_it": it, "curve_level": lv, "final_level": final_level(lv)}
            if not args.no_rollout:
                r.update(evaluate_run(task, path, args))
                print(f"{method}: {path}: " + json.dumps({g: v for g, v in r["terrain"].items()}), flush=True)
            results.setdefault(method, []).append(r)
    except EvalError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    agg = aggregate(results)
    (out / "results.json").write_text(json.dumps({"args": vars(args), "runs": results, "aggregate": agg}, indent=2))
    write_report(results, agg, out)
    if args.training_curves:
        labelled = [(f"{m}: {Path(r['run']).name}", Path(r["run"])) for m, rs in results.items() for r in rs]
        labelled = [(k, p.parent if p.is_file() else p) for k, p in labelled]
        print(f"wrote {write_training_curves(labelled, out / 'training_curves.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
