"""Why a world's episode ends: terminations (falls, base contact) and faults.

Pure functions of the per-step state, all ``(N, ...)`` tensors, no host syncs; ``Faults`` keeps
the fault flags that the step raises before the check and the running fault counts.
"""

from __future__ import annotations

import torch

from envs.config import TerminationCfg
from envs.sim import FAULT_OVERFLOWS, OVERFLOW_BITS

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


class Faults:
    """Faults of ``num_envs`` worlds and their counts since construction (0-d long tensors).

    A world faults when its physics state diverges (``diverged``), MuJoCo-Warp flags an overflow of
    ``envs.sim.FAULT_OVERFLOWS``, its actions held NaN or inf (``action``), or its observations did
    before cleaning (``obs``). A faulted world is reset without a reward or a curriculum move.
    """

    def __init__(self, num_envs: int, device: torch.device):
        n, dev = num_envs, device
        self.action = torch.zeros(n, dtype=torch.bool, device=dev)
        """``(N,)`` worlds whose actions this step held NaN or inf (they act with zeros, then reset)."""
        self.obs = torch.zeros(n, dtype=torch.bool, device=dev)
        """``(N,)`` worlds whose last observations held NaN or inf before cleaning (reset next step)."""
        self.count = torch.zeros((), dtype=torch.long, device=dev)
        """Faulted worlds, all causes."""
        self.non_finite_actions = torch.zeros((), dtype=torch.long, device=dev)
        self.non_finite_obs = torch.zeros((), dtype=torch.long, device=dev)
        self.overflows = torch.zeros((), dtype=torch.long, device=dev)
        """Worlds with a fault overflow (``FAULT_OVERFLOWS``)."""
        self._bit_values = torch.tensor(list(OVERFLOW_BITS.values()), dtype=torch.int32, device=dev)
        self._bit_counts = torch.zeros(len(OVERFLOW_BITS), dtype=torch.long, device=dev)

    def screen_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """``actions (N, J)`` with the rows that hold NaN or inf set to zeros, those worlds flagged in
        ``action``: a non-finite action would pass the clamp and slam the joints to their limits."""
        finite = torch.isfinite(actions).all(dim=1)
        self.action.copy_(~finite)
        return torch.where(finite[:, None], actions, 0.0)

    def check(
        self, qpos: torch.Tensor, qvel: torch.Tensor, overflow: torch.Tensor, max_joint_vel: float
    ) -> torch.Tensor:
        """This step's faults ``(N,)`` bool, counted: ``qpos (N, nq)``, ``qvel (N, nv)``, the
        simulation's ``overflow (N,)`` flags, ``max_joint_vel`` (``cfg.termination``)."""
        flagged = (overflow & FAULT_OVERFLOWS) != 0
        faults = diverged(qpos, qvel, max_joint_vel) | flagged | self.action | self.obs
        self.count += faults.sum()
        self.non_finite_actions += self.action.sum()
        self.non_finite_obs += self.obs.sum()
        self.overflows += flagged.sum()
        self._bit_counts += ((overflow[:, None] & self._bit_values) != 0).sum(dim=0)
        return faults

    @property
    def overflow_bit_counts(self) -> dict[str, int]:
        """Worlds flagged per MuJoCo-Warp overflow bit (``envs.sim.OVERFLOW_BITS``; host sync:
        diagnostics only)."""
        return dict(zip(OVERFLOW_BITS, self._bit_counts.tolist(), strict=True))
