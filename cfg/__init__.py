"""Explicit task registry: name -> (env cfg factory, agent cfg factory).

A task is what ``train.py --task NAME`` and ``play.py --task NAME`` run. Add one by writing two
factories and an entry in ``TASKS``; nothing is discovered by name lookup at run time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cfg.agents import RunnerCfg, student_runner_cfg, teacher_runner_cfg
from cfg.casbot import EnvCfg


def teacher_env_cfg() -> EnvCfg:
    return EnvCfg()


def student_env_cfg() -> EnvCfg:
    cfg = EnvCfg()
    cfg.observations.groups = ("policy", "privileged", "critic", "aux", "disc_state")
    return cfg


def flat_env_cfg() -> EnvCfg:
    cfg = EnvCfg()
    cfg.terrain.kind = "flat"
    cfg.terrain.curriculum = False
    return cfg


def flat_runner_cfg() -> RunnerCfg:
    cfg = teacher_runner_cfg()
    cfg.experiment_name = "casbot_teacher_flat"
    return cfg


@dataclass(frozen=True)
class Task:
    name: str
    env_cfg: Callable[[], EnvCfg]
    agent_cfg: Callable[[], RunnerCfg]
    needs_teacher: bool = False
    description: str = ""


TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task("casbot_teacher", teacher_env_cfg, teacher_runner_cfg, False, "TMP teacher: PPO on proprio + privileged"),
        Task("casbot_teacher_flat", flat_env_cfg, flat_runner_cfg, False, "teacher on flat ground (debugging)"),
        Task("casbot_student", student_env_cfg, student_runner_cfg, True, "TMP student: PPO + discriminator + aux"),
    )
}


class UnknownTaskError(ValueError):
    pass


def get_task(name: str) -> Task:
    if name not in TASKS:
        raise UnknownTaskError(f"unknown task {name!r}; registered tasks: {', '.join(sorted(TASKS))}")
    return TASKS[name]
