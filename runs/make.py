"""The env and the runner of a registered task, and the device they run on.

``cfg.TASKS`` names each task's env class and runner class (``Task.env_class``, ``Task.runner_class``);
``make_env`` and ``make_runner`` import and build them, so no caller picks a class by task kind.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from runs import RunError

if TYPE_CHECKING:
    from cfg import Task
    from envs.config import EnvCfg


def task_named(name: str) -> Task:
    """The registered task ``name``; an unknown name raises ``RunError`` listing the registered ones."""
    from cfg import UnknownTaskError, get_task

    try:
        return get_task(name)
    except UnknownTaskError as e:
        raise RunError(str(e)) from e


def pick_device(arg: str | None) -> str:
    """``arg`` checked (``cpu`` or ``cuda[:i]``, CUDA only where available); None: CUDA if available."""
    import torch

    if arg is None:
        return "cuda:0" if torch.cuda.is_available() else "cpu"
    if arg.startswith("cuda") and not torch.cuda.is_available():
        raise RunError(f"--device {arg}: CUDA is not available on this machine")
    if not (arg == "cpu" or arg.startswith("cuda")):
        raise RunError(f"--device must be 'cpu' or 'cuda[:i]', got {arg!r}")
    return arg


def load_class(dotted: str) -> type:
    """The class a dotted name (``package.module.Name``) names."""
    module, _, name = dotted.rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as e:
        raise RunError(f"no class {dotted!r} in this code ({e})") from e


def make_env(task: Task, env_cfg: EnvCfg, device: str) -> Any:
    """The task's env (``task.env_class``) built from ``env_cfg`` on ``device``.

    The env validates its config (terrain proportions, observation groups, ...) and raises
    ``ValueError`` for a bad one; callers word that for their flags.
    """
    return load_class(task.env_class)(env_cfg, device)


def make_runner(task: Task, env: Any, train_cfg: dict, log_dir: str | None, device: str) -> Any:
    """The task's runner (``task.runner_class``) over ``env``; ``train_cfg`` is ``RunnerCfg.to_dict()``
    (with a ``teacher`` spec for the student tasks). ``log_dir=None`` logs nothing."""
    return load_class(task.runner_class)(env, train_cfg, log_dir=log_dir, device=device)


def env_dims(env: Any) -> dict[str, int]:
    """Width of each observation group of ``env``: ``{group: dim}``."""
    return {k: int(v.shape[-1]) for k, v in env.get_observations().items()}
