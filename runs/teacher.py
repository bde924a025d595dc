"""The frozen teacher of a student run, from the run's options: which teacher run, its servos, its spec.

A student task (``Task.needs_teacher``) learns from a run of its teacher task: ``--teacher`` names
a run under ``<log_root>/<teacher_task>/``, a run folder or a checkpoint
(``tmp_rsl.teacher.resolve_teacher``). ``runs.training`` asks here for the teacher's ``ControlCfg``
(a new student drives the teacher's servos) and for the teacher spec the runner builds the frozen
teacher from; every failure is one ``RunError`` line.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from runs import RunError
from runs.make import env_dims

if TYPE_CHECKING:
    from cfg import Task
    from runs.training import TrainOptions


def check_teacher_task(t_dir: Path, task: Task) -> None:
    """``RunError`` unless the run at ``t_dir`` was trained as a teacher of ``task``: its record's
    task is ``task.teacher_task`` or one of its variants (a task whose method extends the teacher's,
    e.g. ``teacher_flat``). A student run or pack has matching observation sizes, but no teacher."""
    from cfg import TASKS
    from cfg.records import RecordError, read_record

    try:
        trained = read_record(t_dir).get("task")
    except RecordError as e:
        raise RunError(str(e)) from e
    want = task.teacher_task or "casbot_teacher"
    family = TASKS[want].method if want in TASKS else want
    ok = trained in TASKS and (trained == want or TASKS[trained].method.startswith(f"{family}_"))
    if not ok or TASKS[trained].needs_teacher:
        what = f"a run of {trained!r}" if isinstance(trained, str) else "a run whose config.json names no task"
        raise RunError(f"--teacher {t_dir}: {what}, not a teacher; task {task.name} learns from a run of {want}")


def teacher_control(opts: TrainOptions, task: Task) -> tuple[Any, Any]:
    """The ``ControlCfg`` (actuator model, action scale) and the ``GaitCfg`` (the clock) the
    student's teacher trained with, from the teacher's recorded ``config.json``: the student
    imitates the teacher's actions, which mean joint targets only under the teacher's servos, and
    the frozen teacher reads the student env's gait clock, which must run (and stop for standing
    commands, ``gait.still_command``) as it did in the teacher's training."""
    from cfg.records import RecordError, env_from_record, read_record
    from tmp_rsl.teacher import TeacherError, resolve_teacher

    try:
        t_dir, _ = resolve_teacher(
            opts.teacher, Path(opts.log_root) / (task.teacher_task or "casbot_teacher"), opts.teacher_checkpoint
        )
        check_teacher_task(t_dir, task)
        with warnings.catch_warnings():  # fields a teacher record lacks are no concern of its control
            warnings.simplefilter("ignore")
            env = env_from_record(read_record(t_dir)["env"], task.env_cfg(), source=str(t_dir / "config.json"))
        return env.control, env.gait
    except (TeacherError, RecordError) as e:
        raise RunError(str(e)) from e


def teacher_spec(opts: TrainOptions, task: Task, env: Any) -> dict:
    """The frozen teacher of a student task (``tmp_rsl.teacher.load_teacher_spec``), checked against ``env``."""
    from tmp_rsl.teacher import TeacherError, load_teacher_spec, resolve_teacher

    try:
        t_dir, t_ckpt = resolve_teacher(
            opts.teacher, Path(opts.log_root) / (task.teacher_task or "casbot_teacher"), opts.teacher_checkpoint
        )
        check_teacher_task(t_dir, task)
        return load_teacher_spec(t_dir, t_ckpt, env_dims(env), env.num_actions)
    except TeacherError as e:
        raise RunError(str(e)) from e
