"""Shared fixtures: small CPU envs on real MuJoCo-Warp physics (few worlds, 2 terrain levels)."""

from __future__ import annotations

import importlib.util
import os
import sys
import types
from pathlib import Path

os.environ.setdefault("CUDA_VISIBLE_DEVICES", "")
from deploy.render import headless_gl  # noqa: E402

HEADLESS_GL = headless_gl()  # EGL / OSMesa where present (before mujoco is imported), else no rendering

import pytest  # noqa: E402

from cfg import student_env_cfg, teacher_env_cfg  # noqa: E402
from envs.config import EnvCfg  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def load_script(path: str) -> types.ModuleType:
    """A script of the checkout that is no package module (``docs/scripts/NAME.py``,
    ``tools/device/NAME.py``), imported from its file as module ``NAME``."""
    file = ROOT / path
    spec = importlib.util.spec_from_file_location(file.stem, file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[file.stem] = module  # dataclasses and pickling look a class's module up by name
    spec.loader.exec_module(module)
    return module


def small(cfg: EnvCfg, num_envs: int = 4, levels: int = 2) -> EnvCfg:
    cfg.num_envs = num_envs
    cfg.terrain.num_levels = levels
    return cfg


def quiet(cfg: EnvCfg) -> EnvCfg:
    """No randomization, noise or pushes: deterministic nominal robot."""
    cfg.randomization.enabled = False
    cfg.observations.noise.enabled = False
    return cfg


@pytest.fixture(scope="session")
def teacher_env():
    from envs.locomotion_env import CasbotLocomotionEnv

    return CasbotLocomotionEnv(small(teacher_env_cfg()), "cpu")


@pytest.fixture(scope="session")
def student_env():
    from envs.locomotion_env import CasbotLocomotionEnv

    return CasbotLocomotionEnv(small(student_env_cfg()), "cpu")
