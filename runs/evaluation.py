"""The paper's comparison rollout (III.B, Figs. 5-6) and the gait health under held commands.

``evaluate_run`` rolls out one trained run the way ``evaluate.py`` does: robots spread uniformly
over the evaluation terrain types (``envs.terrain.EVAL_GROUPS``, or ``SPLIT_GROUPS`` with up and
down apart) and the given levels, linear velocity commands uniform in ``[-R, R]`` (vx and vy, no
yaw), the training-time randomization and noise, the run's env with the ``--set`` items on top, on the
paper's terrain for every run (``eval_terrain``: 5 cm steps, obstacles and rough noise from level
0 on, whatever ramps a run trained on).
Robots that fall are respawned on their block with a new command; the step of a fall does not
count. Returns tracking error, cost of transport and falls per terrain type
(``envs.mdp.metrics.RolloutMetrics``). ``held_health`` is ``envs.mdp.metrics.held_command_health``
of runs on the nominal robot at level 0 of that terrain under held forward commands.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from runs import LOG_ROOT, RunError
from runs.loading import load_run, place

if TYPE_CHECKING:
    from envs.config import EnvCfg

COMMAND_RANGE = 1.5
"""The paper's evaluation commands: vx and vy uniform in [-1.5, 1.5] m/s (``--command_range``)."""
EVAL_OWNED = {
    "env.num_envs": "--num_envs",
    "env.seed": "--seed",
    "env.commands.init_lin_vel": "--command_range",
    "env.commands.init_yaw": "evaluation commands have no yaw",
    "env.commands.curriculum": "evaluation keeps its commands",
    "env.commands.resample_time_s": "evaluation keeps its commands",
    "env.commands.standing_share": "evaluation commands are uniform",
    "env.commands.forward_share": "evaluation commands are uniform",
    "env.terrain.curriculum": "--levels",
    "env.terrain.stair_height": "every run is evaluated on the paper's terrain",
    "env.terrain.obstacle_height": "every run is evaluated on the paper's terrain",
    "env.terrain.rough_noise": "every run is evaluated on the paper's terrain",
}
"""Env keys that the evaluation sets itself, and where to change them instead (``--set`` refuses them)."""
HELD_COLUMNS = ("speed_ratio", "speed", "torque_at_limit", "foot_force_p50", "foot_force_p90", "action_rate", "falls")
"""The ``held.md`` columns: ``held_command_health`` results."""
NOMINAL = ("env.randomization.enabled=false", "env.randomization.push_robots=false")
"""The nominal robot of ``held_health``: no randomization, no pushes."""
HELD_STEPS = 300
"""``held_health``'s default rollout length [control steps]."""
HELD_WARMUP = 50
"""The first steps of a ``held_health`` rollout, left out of its numbers (``--steps`` must exceed it)."""


def check_rollout_counts(num_envs: int | None, steps: int | None, held: bool) -> None:
    """``--num_envs`` and ``--steps`` (None: the defaults) at least 1; with ``held``, ``--steps``
    beyond the ``HELD_WARMUP`` steps it leaves out. ``RunError`` otherwise."""
    from runs.loading import check_count

    check_count("--num_envs", num_envs)
    check_count("--steps", steps)
    if held and steps is not None and steps <= HELD_WARMUP:
        raise RunError(f"--steps must exceed the {HELD_WARMUP} warm-up steps that --held leaves out, got {steps}")


# ---------------------------------------------------------------------- runs
def expand_seeds(specs: list[str], seeds: list[str] | None) -> list[str]:
    """``PATH`` with ``{seed}`` becomes one spec per seed; specs without it stay as they are."""
    if not seeds:
        bad = [s for s in specs if "{seed}" in s]
        if bad:
            raise RunError(f"--run {bad[0]} has '{{seed}}' but no --seeds were given")
        return list(specs)
    return [s.replace("{seed}", str(k)) for s in specs for k in (seeds if "{seed}" in s else [None])]


def parse_runs(specs: list[str]) -> list[tuple[str, str, Path]]:
    """``[METHOD=]PATH`` -> ``[(method, task, path)]``; the task comes from the run's config.json,
    the method, where not given, from the task (``Task.method``)."""
    from cfg import TASKS
    from tmp_rsl.run_folder import RECORD, RecordError, record_task

    out = []
    for spec in specs:
        method, _, path = spec.rpartition("=")
        p = Path(path)
        run_dir = p.parent if p.is_file() else p
        if not (run_dir / RECORD).is_file():
            raise RunError(f"--run {spec}: {run_dir} is not a run folder (no {RECORD})")
        try:
            task = record_task(run_dir)
        except RecordError as e:
            raise RunError(f"--run {spec}: {e}") from e
        if task is None:
            raise RunError(f"--run {spec}: {run_dir / RECORD} names no task")
        if task not in TASKS:
            raise RunError(f"--run {spec}: run of unknown task {task!r}")
        out.append((method or TASKS[task].method or task, task, p))
    return out


def check_sets(items: list[str], tasks: list[str]) -> list[str]:
    """``--set`` items checked against each task's env config before any rollout; canonical form.

    Only ``env.`` keys, none of ``EVAL_OWNED``; a key or value the config refuses raises ``RunError``.
    This checks keys and types, which a run's record shares with its task's config; ``load_run``
    then applies the items on top of each run's recorded env.
    """
    from cfg import get_task
    from cfg.overrides import OverrideError, apply_overrides, parse_item

    for item in items:
        try:
            key = parse_item(item)[0]
        except OverrideError as e:
            raise RunError(str(e)) from e
        if not key.startswith("env."):
            raise RunError(f"--set {key}: evaluate.py changes env settings only (keys start with env.)")
        if key in EVAL_OWNED:
            raise RunError(f"--set {key}: evaluate.py sets it itself ({EVAL_OWNED[key]})")
    done: list[str] = []
    for task in dict.fromkeys(tasks):
        try:
            done = apply_overrides({"env": get_task(task).env_cfg()}, items)
        except OverrideError as e:
            raise RunError(str(e)) from e
    return done


# ---------------------------------------------------------------------- the rollout
def eval_placement(env: Any, levels: list[int], groups: dict | None = None):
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
            raise RunError(f"the terrain grid has no column of evaluation type {name!r}")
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
    env: Any,
    policy: Callable,
    steps: int,
    levels: list[int],
    command_range: float = COMMAND_RANGE,
    groups: dict | None = None,
) -> dict:
    """Tracking error, CoT and falls per evaluation terrain type (see the module docstring);
    ``groups`` as in ``eval_placement``."""
    import torch

    from envs.locomotion_env import TERMINATION_CAUSES
    from envs.mdp.metrics import RolloutMetrics

    env.cmd_lin_range.fill_(command_range)
    env.cmd_forward_range.fill_(command_range)  # the same tensor under commands.curriculum_axes "all"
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


def eval_terrain(cfg: EnvCfg) -> None:
    """The evaluation's terrain heights on ``cfg``: the paper's (``TerrainCfg``'s defaults), so that
    runs trained on other ramps (the default recipe's flat level 0) are compared on one ground."""
    from envs.terrain import TerrainCfg

    paper = TerrainCfg()
    cfg.terrain.stair_height = paper.stair_height
    cfg.terrain.obstacle_height = paper.obstacle_height
    cfg.terrain.rough_noise = paper.rough_noise


def eval_env_overrides(num_envs: int, seed: int, command_range: float = COMMAND_RANGE) -> Callable[[EnvCfg], None]:
    """The env edits of an evaluation rollout (``load_run``'s ``env_overrides``; ``--set`` items
    reach ``load_run`` as ``sets`` and never touch ``EVAL_OWNED`` keys, so the order is free)."""

    def apply(cfg: EnvCfg) -> None:
        cfg.num_envs = num_envs
        cfg.seed = seed
        cfg.terrain.curriculum = False
        cfg.commands.curriculum = False
        cfg.commands.resample_time_s = 1e9
        cfg.commands.init_lin_vel = command_range
        cfg.commands.init_yaw = 0.0
        cfg.commands.standing_share = 0.0  # respawns draw the same uniform commands for every method
        cfg.commands.forward_share = 0.0
        eval_terrain(cfg)

    return apply


def load_for_rollout(
    task: str,
    run: str | Path,
    num_envs: int,
    seed: int,
    command_range: float,
    device: str | None,
    sets: Sequence[str],
    log_root: str | Path = LOG_ROOT,
    teacher: str | None = None,
):
    """``(env, runner, checkpoint)`` of ``load_run`` for an evaluation rollout of ``run``
    (``eval_env_overrides`` plus the ``--set`` items); a bad run or command range raises ``RunError``."""
    if not command_range > 0:
        raise RunError(f"--command_range must be > 0 m/s, got {command_range}")
    env, runner, ckpt, _ = load_run(
        task,
        run,
        log_root=log_root,
        device=device,
        num_envs=num_envs,
        seed=seed,
        sets=list(sets),
        teacher=teacher,
        env_overrides=eval_env_overrides(num_envs, seed, command_range),
    )
    return env, runner, ckpt


def is_cuda(device: str | None) -> bool:
    """Whether ``device`` (None: CUDA where available) is a CUDA device."""
    import torch

    return (device or ("cuda" if torch.cuda.is_available() else "cpu")).startswith("cuda")


def evaluate_run(
    task: str,
    path: str | Path,
    *,
    num_envs: int | None = None,
    steps: int | None = None,
    levels: list[int] | None = None,
    command_range: float = COMMAND_RANGE,
    sets: Sequence[str] = (),
    split_types: bool = False,
    device: str | None = None,
    seed: int = 0,
    log_root: str | Path = LOG_ROOT,
    teacher: str | None = None,
) -> dict:
    """One run's record of the comparison (see the module docstring): checkpoint, rollout setting
    and ``terrain`` (the metrics per terrain type). ``num_envs`` defaults to 10240 on CUDA and 8 on
    the CPU, ``steps`` to one episode on CUDA and 20 on the CPU, ``levels`` to every level."""
    cuda = is_cuda(device)
    n = num_envs or (10240 if cuda else 8)
    env, runner, ckpt = load_for_rollout(task, path, n, seed, command_range, device, sets, log_root, teacher)
    levels = levels if levels is not None else list(range(env.cfg.terrain.num_levels))
    bad = [lv for lv in levels if not 0 <= lv < env.cfg.terrain.num_levels]
    if bad:
        raise RunError(f"--levels {bad} outside the run's terrain [0, {env.cfg.terrain.num_levels - 1}]")
    steps = steps or (env.max_episode_length if cuda else 20)
    policy = runner.get_inference_policy(device=env.device)
    from envs.terrain import EVAL_GROUPS, SPLIT_GROUPS

    groups = SPLIT_GROUPS if split_types else EVAL_GROUPS
    res = evaluate_rollout(env, policy, steps, levels, command_range, groups)
    return {
        "checkpoint": str(ckpt),
        "num_envs": n,
        "steps": steps,
        "levels": levels,
        "command_range": command_range,
        "overrides": list(sets),
        "split_types": bool(split_types),
        "terrain": res,
    }


# ---------------------------------------------------------------------- gait health
def held_health(
    runs: list[tuple[str, str, Path]],
    commands: Sequence[float],
    *,
    num_envs: int = 64,
    steps: int = HELD_STEPS,
    seed: int = 0,
    device: str | None = None,
    sets: Sequence[str] = (),
    teacher: str | None = None,
    log_root: str | Path = LOG_ROOT,
) -> list[dict]:
    """Each ``(method, task, path)`` run on the nominal robot (``NOMINAL``, then ``sets``) at level 0
    of the paper's terrain (``eval_terrain``) under each held forward command ``vx`` of
    ``commands``: one record per run and command, with ``method``, ``run``, ``checkpoint``, ``vx``
    and the ``held_command_health`` results."""
    from envs.mdp.metrics import held_command_health

    rows = []
    for method, task, path in runs:
        env, runner, ckpt, _ = load_run(
            task,
            path,
            log_root=log_root,
            device=device,
            num_envs=num_envs,
            seed=seed,
            hold_command=True,
            sets=[*NOMINAL, *sets],
            teacher=teacher,
            env_overrides=eval_terrain,
        )
        policy = runner.get_inference_policy(device=env.device)
        for vx in commands:
            place(env, level=0, command=(vx, 0.0, 0.0))  # resets every robot: a fresh episode per command
            h = held_command_health(env, policy, (vx, 0.0, 0.0), steps, warmup=HELD_WARMUP)
            rows.append({"method": method, "run": str(path), "checkpoint": ckpt.name, "vx": vx, **h})
        env.close()
    return rows


def held_table(rows: list[dict]) -> list[str]:
    """``held_health`` records as the lines of a markdown table (``held.md``)."""
    lines = ["| run | vx [m/s] | " + " | ".join(HELD_COLUMNS) + " |", "|---" * (len(HELD_COLUMNS) + 2) + "|"]
    for r in rows:
        lines.append(f"| {r['method']} | {r['vx']:g} | " + " | ".join(f"{r[k]:.3f}" for k in HELD_COLUMNS) + " |")
    return lines
