"""Gait clock, contact-phase mask I_p(t) and quintic swing-foot height reference (paper II.D), and
the per-foot state that clock-free gait terms read (time in the contact mode, planar velocity).
Under ``GaitCfg.still_command`` the phase is held at 0 while a world is commanded to stand
(``hold_still``), so the gait terms ask for both feet on the ground there.

Phase ``p in [0, 1)`` runs at ``1 / cycle_time``. One cycle holds two double-support (DS) phases,
each ``ds_fraction / 2`` of the cycle and centred on ``p = 0`` and ``p = 0.5``, and two
single-support (SS) phases: the left foot stands (right foot swings) for ``p in [0, 0.5)``, the
right foot stands for ``p in [0.5, 1)``. Mask order is ``[left, right]``; DS is ``[1, 1]``, SS is
``[1, 0]`` or ``[0, 1]``.
"""

from __future__ import annotations

import math

import torch


def gait_phase(time_s: torch.Tensor, cycle_time: float) -> torch.Tensor:
    """Phase ``(N,)`` in [0, 1) at time ``time_s (N,)``."""
    return torch.remainder(time_s / cycle_time, 1.0)


def step_phase(steps: torch.Tensor, dt: float, cycle_time: float) -> torch.Tensor:
    """Phase ``(K,)`` float32 after ``steps (K,)`` control steps of ``dt``, computed in float64.

    In float32, ``k * dt`` drifts off the cycle's multiples as ``k`` grows (step 40 of a 0.8 s
    cycle at 0.02 s gives phase 0.99999994, not 0), which would move the double-support windows by
    a step from one cycle to the next; float64 keeps every cycle's windows on the same steps.
    """
    return gait_phase(steps.double() * dt, cycle_time).float()


def clock(phase: torch.Tensor) -> torch.Tensor:
    """Clock input ``(N, 2)``: ``(sin 2 pi p, cos 2 pi p)``."""
    a = 2.0 * math.pi * phase
    return torch.stack([torch.sin(a), torch.cos(a)], dim=-1)


def _ds_half(ds_fraction: float) -> float:
    return ds_fraction / 4.0


BOUNDARY_EPS = 1e-5
"""A phase this close below a double-support window's start counts as inside it (rounding)."""


def stance_mask(phase: torch.Tensor, ds_fraction: float) -> torch.Tensor:
    """Desired contact mask ``I_p(t)`` ``(N, 2)`` float (1 = stance) for ``[left, right]``.

    The two DS windows are the half-open ``[-h, h)`` and ``[0.5 - h, 0.5 + h)``
    (``h = ds_fraction / 4``), tested as one window of the phase modulo half a cycle, so a phase and
    the phase half a cycle on always get swapped masks (the left-right mirror of
    ``envs.mdp.symmetry``), with ``BOUNDARY_EPS`` of slack for phases sampled on a boundary. Both
    windows are therefore equally long: at 40 control steps per cycle each holds 4 steps (a window
    closed at ``1 - h`` and the other open at ``0.5 - h`` would hold 5 and 3).
    """
    h = _ds_half(ds_fraction)
    ds = torch.remainder(phase + h + BOUNDARY_EPS, 0.5) < 2.0 * h
    left = (phase < 0.5) | ds
    right = (phase >= 0.5) | ds
    return torch.stack([left, right], dim=-1).float()


def quintic_rise(tau: torch.Tensor) -> torch.Tensor:
    """Quintic ``10 t^3 - 15 t^4 + 6 t^5`` on [0, 1]: 0 -> 1 with zero velocity and acceleration at both ends."""
    t = tau.clamp(0.0, 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


def swing_height_target(phase: torch.Tensor, ds_fraction: float, swing_height: float) -> torch.Tensor:
    """Reference foot height above terrain ``(N, 2)`` [m]; 0 in stance.

    During a foot's swing window (length ``0.5 - ds_fraction / 2`` of the cycle) normalised time
    ``u in [0, 1]`` maps to a quintic rise to ``swing_height`` at ``u = 0.5`` and a mirrored fall.
    """
    h = _ds_half(ds_fraction)
    length = 0.5 - 2.0 * h

    def one(start: float) -> torch.Tensor:
        u = (phase - start) / length
        inside = (u >= 0.0) & (u <= 1.0)
        tau = torch.where(u < 0.5, 2.0 * u, 2.0 * (1.0 - u))
        return torch.where(inside, swing_height * quintic_rise(tau), torch.zeros_like(phase))

    right_swing = one(h)  # right foot swings while the left stands: p in [h, 0.5 - h]
    left_swing = one(0.5 + h)
    return torch.stack([left_swing, right_swing], dim=-1)


def gait_table(
    num_steps: int, dt: float, cycle_time: float, ds_fraction: float, swing_height: float, device
) -> torch.Tensor:
    """The gait clock over the episode step ``(num_steps, 7)``: columns phase, stance mask (2),
    swing-height target (2), clock (2). It depends on the step alone, so the env gathers one row per
    state update instead of recomputing ~40 small kernels."""
    steps = torch.arange(num_steps, device=device)
    phase = step_phase(steps, dt, cycle_time)
    return torch.cat(
        [
            phase[:, None],
            stance_mask(phase, ds_fraction),
            swing_height_target(phase, ds_fraction, swing_height),
            clock(phase),
        ],
        dim=-1,
    )


def hold_still(row: torch.Tensor, start: torch.Tensor, commands: torch.Tensor, still_command: float) -> torch.Tensor:
    """The gait rows ``(N, 7)`` (``gait_table``'s columns) with the phase held at 0 for the worlds
    commanded to stand still: ``start (7,)`` (the table's row 0: phase 0, both feet in
    stance, no swing target, clock (0, 1)) where ``commands (N, 3)`` have a planar norm and a
    |yaw rate| both ``<= still_command``, ``row`` elsewhere. A turn in place keeps its clock."""
    planar = torch.linalg.vector_norm(commands[:, :2], dim=-1)
    still = (planar <= still_command) & (commands[:, 2].abs() <= still_command)
    return torch.where(still[:, None], start, row)


def update_mode_time(mode_time: torch.Tensor, last_contact: torch.Tensor, contact: torch.Tensor, dt: float) -> None:
    """Advance, in place, the time ``mode_time (N, 2)`` [s] each foot has held its contact state:
    ``dt`` where ``contact (N, 2)`` bool differs from ``last_contact (N, 2)`` (the new mode's first
    step), else ``mode_time + dt``; then ``last_contact`` takes ``contact``."""
    mode_time.copy_(torch.where(contact != last_contact, dt, mode_time + dt))
    last_contact.copy_(contact)


def update_foot_velocity(
    vel: torch.Tensor, last_xy: torch.Tensor, tracked: torch.Tensor, xy: torch.Tensor, dt: float
) -> None:
    """Advance, in place, each foot's planar velocity ``vel (N, 2, 2)`` [m/s]: the finite difference
    of its position ``xy (N, 2, 2)`` over the control step ``dt`` from ``last_xy``, 0 for worlds whose
    ``tracked (N,)`` is False (the first step after a reset, whose ``last_xy`` is the old episode's);
    then ``last_xy`` takes ``xy`` and every world is tracked."""
    vel.copy_(torch.where(tracked[:, None, None], (xy - last_xy) / dt, 0.0))
    last_xy.copy_(xy)
    tracked.fill_(True)
