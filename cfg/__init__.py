"""Explicit task registry: name -> (env cfg factory, agent cfg factory, env class, runner class).

A task is what ``train.py --task NAME`` and ``play.py --task NAME`` run. Add one by writing two
factories and an entry in ``TASKS`` (the env and runner classes default to the locomotion env and
``AtomicOnPolicyRunner``); nothing is discovered by name lookup at run time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cfg.agents import (
    RunnerCfg,
    baseline_runner_cfg,
    oracle_runner_cfg,
    roa_runner_cfg,
    student_runner_cfg,
    teacher_runner_cfg,
    ts_student_runner_cfg,
    ts_teacher_runner_cfg,
)
from cfg.casbot import casbot_se_env_cfg, commanded_walking
from envs.config import EnvCfg


def teacher_env_cfg() -> EnvCfg:
    """The CASBOT SE env under the default recipe (``cfg.casbot.commanded_walking``)."""
    return commanded_walking(casbot_se_env_cfg())


def paper_teacher_env_cfg() -> EnvCfg:
    """The CASBOT SE env with the paper's reward table (the ``EnvCfg`` defaults)."""
    return casbot_se_env_cfg()


def student_env_cfg() -> EnvCfg:
    cfg = teacher_env_cfg()
    cfg.observations.groups = ("policy", "privileged", "critic", "aux", "disc_state")
    return cfg


def flat_env_cfg() -> EnvCfg:
    cfg = teacher_env_cfg()
    cfg.terrain.kind = "flat"
    cfg.terrain.curriculum = False
    return cfg


def flat_runner_cfg() -> RunnerCfg:
    cfg = teacher_runner_cfg()
    cfg.experiment_name = "casbot_teacher_flat"
    return cfg


def paper_runner_cfg() -> RunnerCfg:
    """The teacher under the paper's algorithm table (the ``PPOCfg`` defaults, unbounded noise)."""
    return RunnerCfg(experiment_name="casbot_teacher_paper")


@dataclass(frozen=True)
class Task:
    name: str
    env_cfg: Callable[[], EnvCfg]
    agent_cfg: Callable[[], RunnerCfg]
    needs_teacher: bool = False
    description: str = ""
    teacher_task: str | None = None
    """Task whose runs (``logs/<teacher_task>/``) a bare ``--teacher RUN`` name refers to."""
    method: str = ""
    """Method label in the comparison (evaluate.py): tmp, ts, roa, baseline, oracle, teacher."""
    env_class: str = "envs.locomotion_env.CasbotLocomotionEnv"
    """The env class (``module.Name``) that ``runs.make.make_env`` builds for the task."""
    runner_class: str = "tmp_rsl.runners.AtomicOnPolicyRunner"
    """The runner class (``module.Name``) that ``runs.make.make_runner`` builds for the task."""


TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task(
            "casbot_teacher",
            teacher_env_cfg,
            teacher_runner_cfg,
            False,
            "TMP teacher: PPO on proprio + privileged",
            method="teacher",
        ),
        Task(
            "casbot_teacher_paper",
            paper_teacher_env_cfg,
            paper_runner_cfg,
            False,
            "TMP teacher under the paper's reward and algorithm tables",
            method="teacher_paper",
        ),
        Task(
            "casbot_teacher_flat",
            flat_env_cfg,
            flat_runner_cfg,
            False,
            "teacher on flat ground (debugging)",
            method="teacher_flat",
        ),
        Task(
            "casbot_student",
            student_env_cfg,
            student_runner_cfg,
            True,
            "TMP student: PPO + discriminator + aux",
            teacher_task="casbot_teacher",
            method="tmp",
            runner_class="tmp_rsl.runners.TMPRunner",
        ),
        Task(
            "casbot_oracle",
            teacher_env_cfg,
            oracle_runner_cfg,
            False,
            "Oracle: PPO, actor+critic on the state",
            method="oracle",
        ),
        Task(
            "casbot_baseline",
            teacher_env_cfg,
            baseline_runner_cfg,
            False,
            "Baseline: asymmetric PPO (actor proprio, critic state)",
            method="baseline",
        ),
        Task(
            "casbot_ts_teacher",
            teacher_env_cfg,
            ts_teacher_runner_cfg,
            False,
            "TS teacher: PPO on proprio + privileged latent",
            method="ts_teacher",
        ),
        Task(
            "casbot_ts_student",
            teacher_env_cfg,
            ts_student_runner_cfg,
            True,
            "TS student: DAgger, action imitation + latent reconstruction",
            teacher_task="casbot_ts_teacher",
            method="ts",
            runner_class="tmp_rsl.runners.TMPRunner",
        ),
        Task("casbot_roa", teacher_env_cfg, roa_runner_cfg, False, "ROA: regularized online adaptation", method="roa"),
    )
}


class UnknownTaskError(ValueError):
    pass


def get_task(name: str) -> Task:
    if name not in TASKS:
        raise UnknownTaskError(f"unknown task {name!r}; registered tasks: {', '.join(sorted(TASKS))}")
    return TASKS[name]
