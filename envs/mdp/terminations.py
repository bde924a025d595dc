"""Why a world's episode ends: terminations (falls, base contact) and physics faults.

Pure functions of the per-step state, all ``(N, ...)`` tensors, no host syncs.
"""

from __future__ import annotations

import torch

from envs.config import TerminationCfg

TERMINATION_CAUSES = ("low_base", "tilt", "base_contact")
"""Why a world terminates (``cfg.termination``): base below ``min_base_height`` above the terrain,
|roll| or |pitch| above ``max_tilt``, base touch force above ``base_contact_force``."""


def termination_causes(
    base_height: torch.Tensor, euler: torch.Tensor, base_contact_force: torch.Tensor, cfg: TerminationCfg
) -> torch.Tensor:
    """``(N, 3)`` bool: which of ``TERMINATION_CAUSES`` hold (several may). ``base_height (N,)``
    above the terrain [m], ``euler (N, 3)`` roll, pitch, yaw [rad], ``base_contact_force (N,)`` [N]."""
    low = base_height < cfg.min_base_height
    tilt = (euler[:, :2].abs() > cfg.max_tilt).any(dim=1)
    base_contact = base_contact_force > cfg.base_contact_force
    return torch.stack([low, tilt, base_contact], dim=-1)


def diverged(qpos: torch.Tensor, qvel: torch.Tensor, max_joint_vel: float) -> torch.Tensor:
    """``(N,)`` bool: worlds whose physics state is not finite or moves faster than ``max_joint_vel``."""
    finite = torch.isfinite(qpos).all(dim=1) & torch.isfinite(qvel).all(dim=1)
    return ~finite | (qvel.abs() > max_joint_vel).any(dim=1)
