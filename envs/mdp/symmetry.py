"""Left-right mirror of the CASBOT SE's observations and actions (sagittal-plane symmetry).

Reflecting the world through the robot's sagittal (x-z) plane maps a state of the MDP onto another
state of it: ``y -> -y`` for positions, velocities and forces; roll and yaw (and their rates and
torques, which are pseudo-vectors) change sign, pitch keeps it; the left and right legs swap, and
their roll and yaw joints change sign (both legs share joint axes, see the MJCF); the gait clock
moves half a cycle (the other foot's stance, ``(sin, cos) -> (-sin, -cos)``), so the phase mask and
the contact states swap; the height scan's columns flip. Friction and body weight are unchanged.

``mirror_augment`` is the ``data_augmentation_func`` of rsl-rl's symmetry extension
(``rsl_rl.extensions.Symmetry``, Mittal et al., ICRA 2024): PPO then learns on each mini-batch and
its mirror image (data augmentation) and/or penalises the actor's disagreement with its own mirror
(mirror loss). It is not part of the paper's method: off by default, switched on with
``agent.algorithm.symmetry_cfg`` (``cfg.agents.SymmetryCfg``).

Each group is a frame stack (oldest first) of one frame layout (``envs.locomotion_env``), so one
frame's signed permutation is tiled across the frames. All maps are ``x[..., perm] * sign``.
"""

from __future__ import annotations

import functools

import torch
from tensordict import TensorDict

from envs.robots import casbot_se as robot

NUM_JOINTS = len(robot.LEG_JOINTS)
HEIGHT_MAP_SHAPE = (17, 11)
"""(x points, y points) of the height scan; point ``ix * 11 + iy`` (``meshgrid(..., indexing="ij")``)."""


def joint_mirror() -> tuple[list[int], list[float]]:
    """Signed permutation of the 12 leg joints: ``mirrored[i] = sign[i] * q[perm[i]]``.

    ``left_*`` and ``right_*`` swap; yaw and roll joints (axes z and x) change sign, pitch joints
    and knees (axis y) keep it.
    """
    names = list(robot.LEG_JOINTS)
    perm, sign = [], []
    for name in names:
        side, _, part = name.partition("_")
        other = {"left": "right", "right": "left"}[side] + "_" + part
        perm.append(names.index(other))
        sign.append(-1.0 if ("yaw" in part or "roll" in part) else 1.0)
    return perm, sign


def _vec3(kind: str) -> tuple[list[int], list[float]]:
    """A 3-vector: ``polar`` (velocity, force: ``y`` flips) or ``axial`` (rate, torque, roll-pitch-yaw:
    ``x`` and ``z`` flip)."""
    return [0, 1, 2], ([1.0, -1.0, 1.0] if kind == "polar" else [-1.0, 1.0, -1.0])


def _swap2() -> tuple[list[int], list[float]]:
    return [1, 0], [1.0, 1.0]


def _height_map() -> tuple[list[int], list[float]]:
    nx, ny = HEIGHT_MAP_SHAPE
    return [ix * ny + (ny - 1 - iy) for ix in range(nx) for iy in range(ny)], [1.0] * (nx * ny)


def _unchanged(n: int) -> tuple[list[int], list[float]]:
    return list(range(n)), [1.0] * n


# each frame component's signed permutation, keyed like the env's layouts
_COMPONENTS = {
    "clock": ([0, 1], [-1.0, -1.0]),  # half a cycle on
    "command": ([0, 1, 2], [1.0, -1.0, -1.0]),  # (vx, vy, yaw rate)
    "last_actions": joint_mirror(),
    "action_diff": joint_mirror(),
    "dof_pos": joint_mirror(),
    "dof_vel": joint_mirror(),
    "base_ang_vel": _vec3("axial"),
    "euler": _vec3("axial"),  # roll, pitch, yaw
    "base_lin_vel": _vec3("polar"),
    "friction": _unchanged(1),
    "contact_phase": _swap2(),
    "disturbance_force": ([0, 1], [1.0, -1.0]),  # (fx, fy), world frame
    "disturbance_torque": _vec3("axial"),
    "gait_phase": _swap2(),  # the phase mask I_p [left, right]
    "body_weight": _unchanged(1),
    "height_map": _height_map(),
}


def frame_mirror(layout: dict[str, tuple[int, int]]) -> tuple[torch.Tensor, torch.Tensor]:
    """``(perm, sign)`` ``(D,)`` of one frame with ``layout`` (component -> ``(start, end)``)."""
    dim = max(end for _, end in layout.values())
    perm, sign = list(range(dim)), [1.0] * dim
    for key, (a, b) in layout.items():
        p, s = _COMPONENTS[key]
        if len(p) != b - a:
            raise ValueError(f"mirror of {key!r} has {len(p)} entries, the layout {b - a}")
        perm[a:b] = [a + i for i in p]
        sign[a:b] = s
    if sorted(perm) != list(range(dim)):
        raise ValueError("layout does not tile its frame")
    return torch.tensor(perm), torch.tensor(sign)


@functools.cache
def _group_frames() -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
    from envs import locomotion_env as le  # lazily: the env imports envs.mdp

    shifted = {k: (a + le.PROPRIO_DIM, b + le.PROPRIO_DIM) for k, (a, b) in le.PRIVILEGED_LAYOUT.items()}
    state = {**le.PROPRIO_LAYOUT, **shifted}  # critic / disc_state frame: proprio, then privileged
    return {
        "policy": frame_mirror(le.PROPRIO_LAYOUT),
        "privileged": frame_mirror(le.PRIVILEGED_LAYOUT),
        "critic": frame_mirror(state),
        "disc_state": frame_mirror(state),
        "aux": frame_mirror(le.AUX_LAYOUT),
    }


def group_mirror(group: str, dim: int, device: torch.device | str) -> tuple[torch.Tensor, torch.Tensor]:
    """``(perm, sign)`` ``(dim,)`` of observation group ``group`` stacked to ``dim`` (a multiple of its frame)."""
    return _stacked_mirror(group, dim, torch.device(device))


@functools.cache
def _stacked_mirror(group: str, dim: int, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    frames = _group_frames()
    if group not in frames:
        raise KeyError(f"no mirror for observation group {group!r}; groups with one: {', '.join(frames)}")
    perm, sign = frames[group]
    d = perm.numel()
    if dim % d:
        raise ValueError(f"group {group!r}: width {dim} is not a stack of {d}-wide frames")
    k = dim // d
    perm = (perm[None, :] + d * torch.arange(k)[:, None]).reshape(-1)
    return perm.to(device), sign.repeat(k).to(device)


def mirror_group(group: str, x: torch.Tensor) -> torch.Tensor:
    """Mirror image of observations ``x (..., D)`` of group ``group``."""
    perm, sign = group_mirror(group, x.shape[-1], x.device)
    return x[..., perm] * sign.to(x.dtype)


def mirror_actions(a: torch.Tensor) -> torch.Tensor:
    """Mirror image of joint-target actions ``a (..., 12)`` (offsets from the symmetric default pose)."""
    perm, sign = _action_mirror(a.device)
    return a[..., perm] * sign.to(a.dtype)


@functools.cache
def _action_mirror(device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    p, s = joint_mirror()
    return torch.tensor(p, device=device), torch.tensor(s, device=device)


def mirror_obs(obs: TensorDict) -> TensorDict:
    """Every group of ``obs`` (batch ``(B,)``) mirrored."""
    return TensorDict({k: mirror_group(k, v) for k, v in obs.items()}, batch_size=obs.batch_size, device=obs.device)


def check_env(env) -> None:
    """Raise ``ValueError`` where ``env``'s config breaks the mirror's assumptions: a height scan
    other than 17 x 11 points symmetric about the base's x axis, or a default pose that is not its
    own mirror image (the actions are offsets from it)."""
    o = env.cfg.observations
    (y0, y1, ny), nx = o.height_map_y, o.height_map_x[2]
    if (nx, ny) != HEIGHT_MAP_SHAPE or abs(y0 + y1) > 1e-9:
        raise ValueError(
            f"the mirror needs a {HEIGHT_MAP_SHAPE[0]} x {HEIGHT_MAP_SHAPE[1]} height scan symmetric in y; "
            f"observations.height_map_x/y give {nx} x {ny} points over y in [{y0}, {y1}]"
        )
    q0 = env.default_dof_pos.reshape(-1, NUM_JOINTS)[0].cpu()
    if not torch.allclose(mirror_actions(q0), q0):
        raise ValueError(f"the mirror needs a left-right symmetric default pose, got {q0.tolist()}")


_CHECKED: set[int] = set()


def mirror_augment(
    env=None, obs: TensorDict | None = None, actions: torch.Tensor | None = None
) -> tuple[TensorDict | None, torch.Tensor | None]:
    """rsl-rl's ``data_augmentation_func``: ``obs`` ``(B, ...)`` -> ``(2B, ...)`` (originals, then
    mirror images), the same for ``actions`` ``(B, 12)``; ``None`` stays ``None``. ``env`` (checked
    once by :func:`check_env`) may be None; the layouts are this module's."""
    if env is not None and id(env) not in _CHECKED:
        check_env(env)
        _CHECKED.add(id(env))
    obs_aug = None if obs is None else torch.cat([obs, mirror_obs(obs)], dim=0)
    act_aug = None if actions is None else torch.cat([actions, mirror_actions(actions)], dim=0)
    return obs_aug, act_aug
