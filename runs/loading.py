"""A trained run rebuilt for a rollout: its env from its ``config.json``, its policy from a checkpoint.

``load_run`` is what ``play.py``, ``evaluate.py`` and the diagnostics in ``docs/scripts/`` roll out:
the env the run was last trained in (``cfg.records.env_from_record``; fields the record lacks take
the task's defaults, with a warning), changed by the rollout's own ``env.*`` ``--set`` items, with
the curricula off, and the runner of the task with the checkpoint loaded. ``place`` then puts the
robots on a terrain type and level and may hold a command.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from runs import LOG_ROOT, RunError
from runs.make import env_dims, make_env, make_runner, pick_device, task_named

if TYPE_CHECKING:
    from cfg import Task
    from envs.config import EnvCfg

TERRAIN_CHOICES = ("any", "rough", "discrete", "slope_up", "slope_down", "stairs_up", "stairs_down")
"""``place``'s terrain types (``any``: the columns the env assigned)."""


class LoadedRun(NamedTuple):
    """What ``load_run`` returns."""

    env: Any
    runner: Any
    checkpoint: Path
    run_dir: Path


def task_of_run(run: str | Path) -> str:
    """The task named by the ``config.json`` of a run folder or checkpoint path (no task given)."""
    from tmp_rsl.run_folder import RecordError, record_task

    try:
        task = record_task(run)
    except RecordError as e:
        raise RunError(str(e)) from e
    if task is None:
        raise RunError(f"--task is needed: {run} is not a run folder (or checkpoint) whose config.json names one")
    return task


def check_count(flag: str, value: int | None) -> None:
    """``RunError`` unless ``value`` (None: the default) is at least 1."""
    if value is not None and value < 1:
        raise RunError(f"{flag} must be >= 1, got {value}")


def rollout_env_cfg(
    task: Task,
    run_dir: Path,
    record: dict,
    sets: Sequence[str],
    num_envs: int,
    seed: int,
    hold_command: bool,
) -> EnvCfg:
    """The env config of a rollout: the run's recorded env, ``sets`` (``env.*`` items only) on top,
    ``num_envs`` robots, curricula off (a rollout keeps the terrain and command ranges it starts
    with), and with ``hold_command`` no command resampling."""
    from cfg.overrides import OverrideError, apply_overrides
    from cfg.records import RecordError, env_from_record

    try:  # the env the run trained in, as its config.json records it
        env_cfg = env_from_record(record["env"], task.env_cfg(), source=str(run_dir / "config.json"))
    except RecordError as e:
        raise RunError(str(e)) from e
    bad = [o for o in sets if not o.strip().startswith("env.")]
    if bad:
        raise RunError(f"--set {bad[0]}: a rollout changes env settings only (keys start with env.)")
    try:
        apply_overrides({"env": env_cfg}, list(sets))
    except OverrideError as e:
        raise RunError(str(e)) from e
    env_cfg.num_envs = num_envs
    env_cfg.seed = seed
    env_cfg.terrain.curriculum = False
    env_cfg.commands.curriculum = False
    if hold_command:  # no resampling, and no heading mode rewriting the held yaw rate every step
        env_cfg.commands.resample_time_s = 1e9
        env_cfg.commands.heading_command = False
    return env_cfg


def rollout_teacher(task: Task, record: dict, run_dir: Path, env: Any, teacher: str | None, log_root: Path) -> dict:
    """The frozen teacher of a student run: ``teacher`` (a run or checkpoint) where given, else the
    checkpoint the run's record names where it is on this machine, else (a packed student) the
    teacher actor the record's ``teacher_spec`` describes, untrained: a rollout runs the student's
    actor only, the teacher acts in training alone."""
    from tmp_rsl.teacher import TeacherError, load_teacher_spec, resolve_teacher

    recorded = record.get("teacher")
    try:
        if teacher:
            t_dir, t_ckpt = resolve_teacher(teacher, log_root / (task.teacher_task or ""))
        elif recorded and Path(recorded).is_file():
            t_dir, t_ckpt = Path(recorded).parent, Path(recorded)
        elif isinstance(record.get("teacher_spec"), dict):
            return {**record["teacher_spec"], "state_dict": None, "path": recorded}
        else:
            raise RunError(
                f"student run {run_dir} names teacher {recorded!r}, which is not on this machine"
                " (pass --teacher RUN_OR_CHECKPOINT)"
            )
        return load_teacher_spec(t_dir, t_ckpt, env_dims(env), env.num_actions)
    except TeacherError as e:
        raise RunError(str(e)) from e


def load_run(
    task: str | None,
    run: str | Path,
    *,
    checkpoint: str | None = None,
    log_root: str | Path = LOG_ROOT,
    device: str | None = None,
    num_envs: int | None = None,
    seed: int = 0,
    hold_command: bool = False,
    sets: Sequence[str] = (),
    teacher: str | None = None,
    env_overrides: Callable[[EnvCfg], Any] | None = None,
) -> LoadedRun:
    """Env + policy of a run for a rollout (see the module docstring).

    ``run`` is a run name under ``log_root/<task>/``, a run folder or a checkpoint file (``checkpoint``
    names one inside the folder; default: the latest). ``task`` None: the one the run's config.json
    names. ``num_envs`` defaults to 64 on CUDA and 4 on the CPU. ``sets`` are ``env.KEY=VALUE``
    items applied after the run's own; ``env_overrides(env_cfg)`` may edit the config last, before
    the env is built (evaluation). ``teacher``: a student run's teacher, where it is not at the path
    its record names. Torch's seed is ``seed`` after loading.
    """
    import torch

    from cfg.records import RecordError, read_record
    from tmp_rsl.checkpoints import CheckpointError
    from tmp_rsl.teacher import TeacherError, resolve_teacher

    spec = task_named(task if task is not None else task_of_run(run))
    try:
        run_dir, ckpt = resolve_teacher(str(run), Path(log_root) / spec.name, checkpoint)
    except TeacherError as e:
        raise RunError(str(e).replace("teacher ", "")) from e
    try:
        record = read_record(run_dir)
    except RecordError as e:
        raise RunError(str(e)) from e
    if record.get("task", spec.name) != spec.name:
        raise RunError(f"run {run_dir} was trained as {record.get('task')!r}, not {spec.name!r}")
    check_count("--num_envs", num_envs)
    if not isinstance(record.get("agent"), dict):
        raise RunError(f"{run_dir / 'config.json'} has no agent section (not a run written by train.py?)")
    device = pick_device(device)
    n = num_envs or (64 if device.startswith("cuda") else 4)
    env_cfg = rollout_env_cfg(spec, run_dir, record, sets, n, seed, hold_command)
    if env_overrides is not None:
        env_overrides(env_cfg)
    try:
        env = make_env(spec, env_cfg, device)
    except ValueError as e:  # the env's own config checks (a --set value it refuses, ...)
        raise RunError(f"invalid env config: {e}") from e
    agent = dict(record["agent"])
    if spec.needs_teacher:
        agent["teacher"] = rollout_teacher(spec, record, run_dir, env, teacher, Path(log_root))
    try:
        runner = make_runner(spec, env, agent, None, device)
    except TeacherError as e:  # a teacher checkpoint that does not fit its recorded actor
        raise RunError(str(e)) from e
    except (KeyError, TypeError, ValueError, AttributeError) as e:  # a section missing or of the wrong type
        what = f"misses {e}" if isinstance(e, KeyError) else f"does not build: {type(e).__name__}: {_one_line(e)}"
        raise RunError(f"{run_dir / 'config.json'}: the agent section {what}") from e
    try:
        runner.load(str(ckpt), map_location=device)
    except CheckpointError as e:
        raise RunError(str(e)) from e
    except Exception as e:
        raise RunError(f"checkpoint {ckpt} cannot be loaded: {type(e).__name__}: {_one_line(e)}") from e
    torch.manual_seed(seed)
    return LoadedRun(env, runner, ckpt, run_dir)


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())


def place(env: Any, terrain: str = "any", level: int | None = None, command: Sequence[float] | None = None) -> None:
    """Put every robot on a column of ``terrain`` (one of ``TERRAIN_CHOICES``; ``any``: where it is)
    at ``level`` (None: its curriculum level), and set every command to ``command`` (vx, vy, yaw)."""
    import torch

    from envs.terrain import TerrainType

    cols = env.terrain_cols
    if terrain != "any":
        want = TerrainType[terrain.upper()]
        match = (env.tterrain.types == int(want)).nonzero().flatten()
        if match.numel() == 0:
            raise RunError(f"terrain {terrain} has no column in this terrain grid")
        cols = match[torch.arange(env.num_envs, device=env.device) % match.numel()]
    levels = env.terrain_levels
    if level is not None:
        if not 0 <= level < env.cfg.terrain.num_levels:
            raise RunError(f"--level must be in [0, {env.cfg.terrain.num_levels - 1}]")
        levels = torch.full_like(levels, level)
    env.place_envs(levels, cols)
    if command is not None:
        env.commands[:] = torch.tensor(list(command), device=env.device)
