"""Where the config lives: the env's config (``envs.config``) takes its robot from the task; the
CASBOT SE task package (``cfg``) gives it; imports go from the task package to the env and the
learning code, never back."""

from __future__ import annotations

import ast
import dataclasses
import sys
from pathlib import Path

import pytest

import cfg.casbot
import envs.config
from cfg import paper_teacher_env_cfg
from envs.robots.casbot_se import casbot_se_cfg

ROOT = Path(__file__).resolve().parents[1]


def _imported(package: str) -> set[str]:
    """Top-level package names that the modules under ``package/`` import (any scope)."""
    out = set()
    for file in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(file.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                out.add(node.module.split(".")[0])
    return out


def test_no_import_goes_back_up():
    assert not {"cfg", "runs", "tmp_rsl"} & _imported("envs")
    # the learning code stands on its own: torch, tensordict and rsl-rl
    assert _imported("tmp_rsl") - set(sys.stdlib_module_names) <= {"tmp_rsl", "torch", "tensordict", "rsl_rl"}


def test_env_cfg_takes_its_robot_from_the_task():
    with pytest.raises(TypeError, match="robot"):
        envs.config.EnvCfg()
    assert paper_teacher_env_cfg() == envs.config.EnvCfg(robot=casbot_se_cfg())
    # the robot stays where run records have it (config.json's env section, in field order)
    names = [f.name for f in dataclasses.fields(envs.config.EnvCfg)]
    assert names[:4] == ["num_envs", "episode_length_s", "seed", "robot"]


def test_cfg_casbot_names_are_the_env_configs():
    for name in ("EnvCfg", "RewardsCfg", "RewardTerm", "ObservationsCfg", "CommandsCfg", "RandomizationCfg"):
        assert getattr(cfg.casbot, name) is getattr(envs.config, name)
    assert cfg.casbot.casbot_se_env_cfg() == paper_teacher_env_cfg()
