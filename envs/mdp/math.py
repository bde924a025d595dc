"""Batched rotation helpers. Quaternions are MuJoCo's ``(w, x, y, z)``; all functions are pure torch."""

from __future__ import annotations

import torch


def quat_rotate_inverse(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate world vectors ``v (N,3)`` into the frame of ``q (N,4)``: ``R(q)^T v``."""
    w = q[:, 0:1]
    u = q[:, 1:4]
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v - w * t + torch.cross(u, t, dim=-1)


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors ``v (N,3)`` from the frame of ``q (N,4)`` to the world: ``R(q) v``."""
    w = q[:, 0:1]
    u = q[:, 1:4]
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def euler_xyz_from_quat(q: torch.Tensor) -> torch.Tensor:
    """Roll, pitch, yaw ``(N,3)`` [rad] (intrinsic z-y-x / extrinsic x-y-z convention)."""
    w, x, y, z = q.unbind(-1)
    roll = torch.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = torch.asin((2.0 * (w * y - z * x)).clamp(-1.0, 1.0))
    return torch.stack([roll, pitch, yaw_from_quat(q)], dim=-1)


def yaw_from_quat(q: torch.Tensor) -> torch.Tensor:
    """Yaw ``(N,)`` [rad] of quaternions ``q (N,4)`` (w, x, y, z), as in ``euler_xyz_from_quat``."""
    w, x, y, z = q.unbind(-1)
    return torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_from_yaw(yaw: torch.Tensor) -> torch.Tensor:
    """Quaternion ``(N,4)`` of a rotation by ``yaw (N,)`` about z."""
    h = 0.5 * yaw
    zeros = torch.zeros_like(h)
    return torch.stack([torch.cos(h), zeros, zeros, torch.sin(h)], dim=-1)


def rotate_xy_by_yaw(xy: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Rotate points ``xy (N,P,2)`` by ``yaw (N,)``."""
    c = torch.cos(yaw)[:, None]
    s = torch.sin(yaw)[:, None]
    x, y = xy[..., 0], xy[..., 1]
    return torch.stack([c * x - s * y, s * x + c * y], dim=-1)
