"""Bitwise rollout reference: the env's observations, rewards and dones over a fixed-seed rollout
must not change when the env's code is reorganised.

The reference (``tests/data/rollout_reference.pt``) holds, per step, a SHA-256 of every observation
group and the rewards, dones and time-outs in full, for the paper-table teacher config and the
student config (4 worlds, 2 terrain levels, all randomization, random actions). A change that is
meant to alter the env's numbers regenerates it on purpose:

    TMP_RSL_WRITE_REFERENCE=1 python3 -m pytest tests/test_rollout_reference.py
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest
import torch

from cfg import paper_teacher_env_cfg, student_env_cfg
from envs.locomotion_env import CasbotLocomotionEnv
from tests.conftest import small

REFERENCE = Path(__file__).parent / "data" / "rollout_reference.pt"
STEPS = 24


def _digest(x: torch.Tensor) -> str:
    return hashlib.sha256(x.detach().contiguous().cpu().numpy().tobytes()).hexdigest()


def _rollout(cfg) -> dict:
    """``STEPS`` steps of seeded random actions; per step the digests and the reward/done tensors."""
    cfg.commands.resample_time_s = 0.1  # resample on the timer within the rollout
    cfg.episode_length_s = 0.3  # time-outs (and so the curricula) within the rollout
    env = CasbotLocomotionEnv(cfg, "cpu")
    gen = torch.Generator().manual_seed(7)
    out: dict[str, list] = {"obs": [], "rewards": [], "dones": [], "time_outs": []}
    obs = env.get_observations()
    out["obs"].append({k: _digest(v) for k, v in sorted(obs.items())})
    for _ in range(STEPS):
        actions = torch.randn(env.num_envs, env.num_actions, generator=gen) * 0.5
        obs, rew, dones, extras = env.step(actions)
        out.setdefault("resets", 0)
        out["resets"] += int(dones.sum())
        out["obs"].append({k: _digest(v) for k, v in sorted(obs.items())})
        out["rewards"].append(rew.clone())
        out["dones"].append(dones.clone())
        out["time_outs"].append(extras["time_outs"].clone())
    return out


CASES = {
    "teacher_paper": lambda: small(paper_teacher_env_cfg()),
    "student": lambda: _student(small(paper_teacher_env_cfg())),
    "teacher_heading": lambda: _heading(small(paper_teacher_env_cfg())),
}


def _student(cfg):
    cfg.observations.groups = student_env_cfg().observations.groups
    return cfg


def _heading(cfg):
    cfg.commands.heading_command = True
    return cfg


@pytest.mark.parametrize("name", sorted(CASES))
def test_rollout_matches_reference_bitwise(name):
    got = _rollout(CASES[name]())
    if os.environ.get("TMP_RSL_WRITE_REFERENCE"):
        ref = torch.load(REFERENCE, weights_only=True) if REFERENCE.exists() else {}
        ref[name] = got
        REFERENCE.parent.mkdir(exist_ok=True)
        torch.save(ref, REFERENCE)
        pytest.skip(f"reference for {name} written")
    ref = torch.load(REFERENCE, weights_only=True)[name]
    for t in range(STEPS + 1):
        assert got["obs"][t] == ref["obs"][t], f"observations differ from the reference at step {t}"
        if t < STEPS:
            for key in ("rewards", "dones", "time_outs"):
                assert torch.equal(got[key][t], ref[key][t]), f"{key} differ from the reference at step {t}"
