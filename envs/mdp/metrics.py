"""Evaluation metrics of the paper's comparison (Figs. 5-6), as pure tensor functions.

- velocity tracking error ``|| CMD_xy - v_xy ||_2`` per step (base-frame velocity, as commanded);
- mechanical power ``P = sum_j |tau_j * qdot_j|`` [W] per step;
- cost of transport (Lee et al. 2020, the paper's ref. [12]) ``CoT = E / (m g d)``: energy
  ``E = sum_t P_t dt`` over the distance ``d = sum_t |v_xy,t| dt`` travelled, of a robot of mass
  ``m``. Aggregated over many robots as total energy over total weight-distance (ratio of sums),
  which stays finite where single robots barely move.

:class:`RolloutMetrics` accumulates them per env on the device (no host syncs) and reduces them
per group of envs (terrain type) at the end. :class:`StepLog` gathers what the env logs every
step (``extras["log"]``), the health scalars among them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from envs.locomotion_env import CasbotLocomotionEnv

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


def masked_quantiles(x: torch.Tensor, mask: torch.Tensor, qs: tuple[float, ...] | torch.Tensor) -> torch.Tensor:
    """Quantiles of the entries of ``x`` where ``mask`` holds, ``(M,), (M,) -> (len(qs),)``.

    Lower empirical quantile (the sorted entry at ``floor(q (k - 1))`` of the ``k`` selected), 0
    where nothing is selected; sort and gather only. Inside a CUDA graph pass ``qs`` as a tensor on
    ``x``'s device (a tuple is copied to the device on each call, which a capture does not allow).
    """
    q = qs if isinstance(qs, torch.Tensor) else torch.tensor(qs, dtype=x.dtype, device=x.device)
    if x.numel() == 0:
        return torch.zeros_like(q)
    vals = torch.sort(torch.where(mask, x, torch.full_like(x, float("inf")))).values
    k = mask.sum()
    idx = torch.floor(q * (k - 1).clamp(min=0).to(x.dtype)).long()
    out = vals.gather(0, idx)
    return torch.where(k > 0, out, torch.zeros_like(out))


HEALTH_NAMES = ("torque_at_limit", "foot_force_p50", "foot_force_p90", "action_rate", "speed_ratio", "yaw_ratio")
"""What :func:`health` returns, in order (logged as ``/health/<name>``)."""


def health(
    torques: torch.Tensor,
    torque_limit: torch.Tensor,
    foot_forces: torch.Tensor,
    foot_contact: torch.Tensor,
    body_weight: torch.Tensor,
    actions: torch.Tensor,
    last_actions: torch.Tensor,
    cmd_xy: torch.Tensor,
    v_xy: torch.Tensor,
    cmd_yaw: torch.Tensor | None = None,
    yaw_rate: torch.Tensor | None = None,
    moving: float = 0.2,
    turning: float = 0.2,
    quantiles: torch.Tensor | None = None,
) -> torch.Tensor:
    """Scalars that tell a walker from a stomper, for one control step, ``(6,)`` (``HEALTH_NAMES``).

    - ``torque_at_limit``: share of joint torques ``(N, J)`` within 1 % of their limit ``(N or 1, J)``;
    - ``foot_force_p50/p90``: median and 90th percentile of the contact force of the feet in contact
      ``(N, F)``, over each robot's weight ``(N,)`` [N / N];
    - ``action_rate``: mean ``|a_t - a_(t-1)|`` over joints and robots [action units];
    - ``speed_ratio``: velocity along the command over the commanded speed, ``sum(v . c) / sum |c|^2``
      over the robots commanded at least ``moving`` m/s ``(N, 2)`` (0 when none is);
    - ``yaw_ratio``: the same for turning, ``sum(w c) / sum c^2`` of the yaw rate ``w (N,)`` and its
      command ``c (N,)`` over the robots commanded at least ``turning`` rad/s (0 when none is or
      ``cmd_yaw`` is not given).

    ``quantiles``: the tensor ``(0.5, 0.9)`` on the device, made once by a caller inside a CUDA graph.
    """
    at_limit = (torques.abs() >= 0.99 * torque_limit).float().mean()
    rel = (foot_forces / body_weight[:, None]).reshape(-1)
    q = (0.5, 0.9) if quantiles is None else quantiles
    p50, p90 = masked_quantiles(rel, foot_contact.reshape(-1), q).unbind(0)
    rate = (actions - last_actions).abs().mean()
    c2 = (cmd_xy * cmd_xy).sum(dim=-1)
    w = (c2 >= moving * moving).to(v_xy.dtype)
    ratio = (w * (v_xy * cmd_xy).sum(dim=-1)).sum() / (w * c2).sum().clamp(min=1e-6)
    if cmd_yaw is None or yaw_rate is None:
        yaw = torch.zeros_like(ratio)
    else:
        y2 = cmd_yaw * cmd_yaw
        wy = (y2 >= turning * turning).to(yaw_rate.dtype)
        yaw = (wy * yaw_rate * cmd_yaw).sum() / (wy * y2).sum().clamp(min=1e-6)
    return torch.stack([at_limit, p50, p90, rate, ratio, yaw])


LOG_SCALARS: tuple[tuple[str, Callable[[CasbotLocomotionEnv], torch.Tensor]], ...] = (
    ("/terrain/level", lambda env: env.terrain_levels.float().mean()),
    ("/commands/lin_vel_range", lambda env: env.cmd_lin_range.float()),
    ("/commands/forward_range", lambda env: env.cmd_forward_range.float()),
    ("/commands/yaw_range", lambda env: env.cmd_yaw_range.float()),
    ("/faults/count", lambda env: env.faults.count.float()),
    ("/faults/overflow", lambda env: env.faults.overflows.float()),
    ("/faults/non_finite_actions", lambda env: env.faults.non_finite_actions.float()),
    ("/faults/non_finite_obs", lambda env: env.faults.non_finite_obs.float()),
    ("/rew/clipped_fraction", lambda env: env.reward_manager.clipped_fraction),
    ("/rew/clipped_by_contact_forces", lambda env: env.reward_manager.clipped_by_contact),
)
"""The logged scalars besides the per-term means and the health rows: name and value (0-d) of an env."""


class StepLog:
    """The scalars an env logs every step, by ``names``: each reward term's per-second episode mean
    over the worlds that finished an episode (``/rew/<term>``, ``reward_names`` in the reward
    manager's order), ``LOG_SCALARS``, then the :func:`health` rows (``/health/<name>``)."""

    def __init__(self, reward_names: list[str], device: torch.device):
        self.names = [f"/rew/{k}" for k in reward_names] + [k for k, _ in LOG_SCALARS]
        self.names += [f"/health/{k}" for k in HEALTH_NAMES]
        self.health = torch.zeros(len(HEALTH_NAMES), device=device)
        """This step's :func:`health` scalars, ``(6,)``, taken before the resets."""
        self._quantiles = torch.tensor((0.5, 0.9), device=device)  # made once: the step is captured

    def take_health(self, env: CasbotLocomotionEnv) -> None:
        """:func:`health` of ``env``'s state this step into ``health``."""
        limit = env.sim.model_fields["actuator_forcerange"][..., 1]
        self.health.copy_(
            health(
                env.torques,
                limit,
                env.foot_forces,
                env.foot_contact,
                env.total_mass * GRAVITY,
                env.actions,
                env.last_actions,
                env.commands[:, :2],
                env.base_lin_vel[:, :2],
                env.commands[:, 2],
                env.base_ang_vel[:, 2],
                quantiles=self._quantiles,
            )
        )

    def values(self, env: CasbotLocomotionEnv) -> torch.Tensor:
        """Every logged scalar of ``env``, ``(len(names),)``, a new tensor."""
        per_term = env.reward_manager.mean_of_finished()
        other = torch.stack([value(env) for _, value in LOG_SCALARS])
        return torch.cat([per_term, other, self.health])


def held_command_health(env, policy, command: tuple[float, float, float], steps: int = 300, warmup: int = 50) -> dict:
    """Roll out ``policy`` (observations -> actions) with every robot holding ``command`` (vx, vy,
    yaw rate) from where the env placed it, and pool :func:`health`'s quantities over the steps
    after ``warmup`` of the robots that have not fallen (a robot that falls leaves the pool).

    Returns ``HEALTH_NAMES`` other than ``yaw_ratio`` (foot-force quantiles over all pooled
    contacts) plus ``falls`` per robot and ``speed`` (the mean velocity along the command [m/s]).
    Host syncs each step: a diagnostic.
    """
    if steps <= warmup:
        raise ValueError(f"held_command_health: steps ({steps}) must exceed warmup ({warmup})")
    dev = env.device
    cmd = torch.tensor(command, dtype=torch.float32, device=dev)
    env.cfg.commands.resample_time_s = 1e9
    env.commands[:] = cmd
    obs = env.get_observations()
    up = torch.ones(env.num_envs, dtype=torch.bool, device=dev)
    limit_all = env.sim.model_fields["actuator_forcerange"][..., 1]
    at_limit = joints = rate = vc = c2 = along = 0.0
    forces = []
    for t in range(steps):
        with torch.inference_mode():
            actions = policy(obs)
        obs, _, dones, extras = env.step(actions)
        up &= ~(dones & ~extras["time_outs"])
        env.commands[:] = cmd  # a reset world drew a new command
        if t < warmup or not up.any():
            continue
        limit = limit_all[up] if limit_all.shape[0] == env.num_envs else limit_all
        tau = env.torques[up]
        at_limit += float((tau.abs() >= 0.99 * limit).sum())
        joints += tau.numel()
        contact = env.foot_contact[up]
        forces.append((env.foot_forces[up] / (env.total_mass[up] * GRAVITY)[:, None])[contact])
        rate += float((env.actions[up] - env.last_actions[up]).abs().mean()) * int(up.sum())
        v, c = env.base_lin_vel[up, :2], env.commands[up, :2]
        vc += float((v * c).sum())
        c2 += float((c * c).sum())
        along += float(((v * c).sum(dim=-1) / torch.linalg.vector_norm(c, dim=-1).clamp(min=1e-6)).sum())
    pooled = torch.cat(forces) if forces else torch.zeros(0, device=dev)
    p50, p90 = masked_quantiles(pooled, torch.ones_like(pooled, dtype=torch.bool), (0.5, 0.9)).tolist()
    n_up = max(1.0, joints / env.num_actions)  # robot-steps in the pool
    return {
        "torque_at_limit": at_limit / max(joints, 1.0),
        "foot_force_p50": p50,
        "foot_force_p90": p90,
        "action_rate": rate / n_up,
        "speed_ratio": vc / c2 if c2 > 0 else 0.0,
        "speed": along / n_up,
        "falls": float((~up).float().mean()),
    }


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
