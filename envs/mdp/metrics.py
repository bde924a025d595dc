"""Evaluation metrics of the paper's comparison (Figs. 5-6), as pure tensor functions.

- velocity tracking error ``|| CMD_xy - v_xy ||_2`` per step (base-frame velocity, as commanded);
- mechanical power ``P = sum_j |tau_j * qdot_j|`` [W] per step;
- cost of transport (Lee et al. 2020, the paper's ref. [12]) ``CoT = E / (m g d)``: energy
  ``E = sum_t P_t dt`` over the distance ``d = sum_t |v_xy,t| dt`` travelled, of a robot of mass
  ``m``. Aggregated over many robots as total energy over total weight-distance (ratio of sums),
  which stays finite where single robots barely move.

:class:`RolloutMetrics` accumulates them per env on the device (no host syncs) and reduces them
per group of envs (terrain type) at the end.
"""

from __future__ import annotations

import torch

GRAVITY = 9.81


def tracking_error(cmd_xy: torch.Tensor, v_xy: torch.Tensor) -> torch.Tensor:
    """``(N, 2), (N, 2) -> (N,)``: Euclidean velocity tracking error [m/s]."""
    return torch.linalg.vector_norm(cmd_xy - v_xy, dim=-1)


def mechanical_power(torques: torch.Tensor, dof_vel: torch.Tensor) -> torch.Tensor:
    """``(N, J), (N, J) -> (N,)``: ``sum_j |tau_j qdot_j|`` [W]."""
    return (torques * dof_vel).abs().sum(dim=-1)


def cost_of_transport(energy: torch.Tensor, mass: torch.Tensor, distance: torch.Tensor) -> torch.Tensor:
    """``E / (m g d)`` elementwise (dimensionless); ``nan`` where nothing moved."""
    denom = mass * GRAVITY * distance
    return torch.where(denom > 0, energy / denom.clamp(min=1e-12), torch.full_like(energy, float("nan")))


class RolloutMetrics:
    """Per-env sums over the steps of a rollout (only steps that did not end in a reset count)."""

    def __init__(self, num_envs: int, device: torch.device | str, cause_names: tuple[str, ...] = ()):
        z = lambda: torch.zeros(num_envs, dtype=torch.float64, device=device)  # noqa: E731
        self.err_sum, self.steps, self.energy, self.weight_distance = z(), z(), z(), z()
        self.distance, self.falls, self.faults = z(), z(), z()
        self.cause_names = tuple(cause_names)
        self.cause_counts = torch.zeros(num_envs, len(self.cause_names), dtype=torch.float64, device=device)
        """``(N, C)`` falls per env for which cause ``c`` held (a fall may count for several)."""

    def add(
        self,
        cmd_xy: torch.Tensor,
        v_xy: torch.Tensor,
        torques: torch.Tensor,
        dof_vel: torch.Tensor,
        mass: torch.Tensor,
        dt: float,
        valid: torch.Tensor,
        fell: torch.Tensor,
        causes: torch.Tensor | None = None,
        faults: torch.Tensor | None = None,
    ) -> None:
        """One control step; ``valid (N,)`` bool marks steps that count, ``fell (N,)`` falls,
        ``causes (N, C)`` bool which of ``cause_names`` held (counted where ``fell``), ``faults (N,)``
        worlds reset because their physics diverged (not falls of the policy)."""
        w = valid.double()
        speed = torch.linalg.vector_norm(v_xy, dim=-1).double()
        self.err_sum += w * tracking_error(cmd_xy, v_xy).double()
        self.steps += w
        self.energy += w * mechanical_power(torques, dof_vel).double() * dt
        self.distance += w * speed * dt
        self.weight_distance += w * mass.double() * GRAVITY * speed * dt
        self.falls += fell.double()
        if causes is not None:
            self.cause_counts += (causes & fell[:, None]).double()
        if faults is not None:
            self.faults += faults.double()

    def reduce(self, groups: torch.Tensor, names: list[str]) -> dict[str, dict[str, float]]:
        """Per group ``g`` (``groups (N,)`` long in ``[0, len(names))``): tracking error, CoT, falls
        and physics faults per robot (and, with ``cause_names``, ``falls_by_cause``: per robot, for
        each cause)."""
        out = {}
        for g, name in enumerate(names):
            m = groups == g
            steps = float(self.steps[m].sum())
            wd = float(self.weight_distance[m].sum())
            out[name] = {
                "tracking_error": float(self.err_sum[m].sum()) / steps if steps > 0 else float("nan"),
                "cot": float(self.energy[m].sum()) / wd if wd > 0 else float("nan"),
                "falls_per_robot": float(self.falls[m].sum()) / max(int(m.sum()), 1),
                "faults_per_robot": float(self.faults[m].sum()) / max(int(m.sum()), 1),
                "robots": int(m.sum()),
                "steps": steps,
            }
            if self.cause_names:
                per_robot = self.cause_counts[m].sum(dim=0) / max(int(m.sum()), 1)
                out[name]["falls_by_cause"] = dict(zip(self.cause_names, per_robot.tolist(), strict=True))
        return out
