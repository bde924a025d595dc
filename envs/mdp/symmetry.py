"""Left-right mirror of a robot's observations and actions (sagittal-plane symmetry).

Reflecting the world through the robot's sagittal (x-z) plane maps a state of the MDP onto another
state of it: ``y -> -y`` for positions, velocities and forces; roll and yaw (and their rates and
torques, which are pseudo-vectors) change sign, pitch keeps it; the left and right legs swap, and
their roll and yaw joints change sign (``RobotCfg.mirror_joints`` / ``mirror_sign``); the gait clock
moves half a cycle (the other foot's stance, ``(sin, cos) -> (-sin, -cos)``), so the phase mask and
the contact states swap; the height scan's columns flip. Friction and body weight are unchanged.

``mirror_augment`` is the ``data_augmentation_func`` of rsl-rl's symmetry extension
(``rsl_rl.extensions.Symmetry``, Mittal et al., ICRA 2024): PPO then learns on each mini-batch and
its mirror image (data augmentation) and/or penalises the actor's disagreement with its own mirror
(mirror loss). It is not part of the paper's method: off by default, switched on with
``agent.algorithm.symmetry_cfg`` (``cfg.agents.SymmetryCfg``).

Each group is a frame stack (oldest first) of one frame layout (``envs.mdp.layout``), so one
frame's signed permutation is tiled across the frames. All maps are ``x[..., perm] * sign``.

A ``Mirror`` holds the maps of one env config (its robot and its height scan); ``mirror_augment``
uses the mirror of the env it is given. The module-level functions (``mirror_group``,
``mirror_actions``, ``mirror_obs``; the names ``agent.symmetric_actor`` gives its networks) are
the default config's: the ``EnvCfg`` defaults on the CASBOT SE. For the symmetric actor on
another robot, point ``agent.symmetric_actor.obs_mirror_func`` / ``action_mirror_func`` at
functions of that robot's ``Mirror`` (``docs/robots.md``).
"""

from __future__ import annotations

import functools
import weakref

import torch
from tensordict import TensorDict

from envs.config import EnvCfg
from envs.mdp.layout import env_layout

Map = tuple[list[int], list[float]]
"""A signed permutation ``(perm, sign)``: ``mirrored[i] = sign[i] * x[perm[i]]``."""


def _vec3(kind: str) -> Map:
    """A 3-vector: ``polar`` (velocity, force: ``y`` flips) or ``axial`` (rate, torque, roll-pitch-yaw:
    ``x`` and ``z`` flip)."""
    return [0, 1, 2], ([1.0, -1.0, 1.0] if kind == "polar" else [-1.0, 1.0, -1.0])


def _swap2() -> Map:
    return [1, 0], [1.0, 1.0]


def _height_map(nx: int, ny: int) -> Map:
    """Point ``ix * ny + iy`` (``meshgrid(..., indexing="ij")``) -> its reflection ``iy -> ny - 1 - iy``."""
    return [ix * ny + (ny - 1 - iy) for ix in range(nx) for iy in range(ny)], [1.0] * (nx * ny)


def _unchanged(n: int) -> Map:
    return list(range(n)), [1.0] * n


def _components(joints: Map, height_map: tuple[int, int]) -> dict[str, Map]:
    """Each frame component's signed permutation, keyed like the layouts (``envs.mdp.layout``)."""
    return {
        "clock": ([0, 1], [-1.0, -1.0]),  # half a cycle on
        "command": ([0, 1, 2], [1.0, -1.0, -1.0]),  # (vx, vy, yaw rate)
        "last_actions": joints,
        "action_diff": joints,
        "dof_pos": joints,
        "dof_vel": joints,
        "base_ang_vel": _vec3("axial"),
        "euler": _vec3("axial"),  # roll, pitch, yaw
        "base_lin_vel": _vec3("polar"),
        "friction": _unchanged(1),
        "contact_phase": _swap2(),
        "disturbance_force": ([0, 1], [1.0, -1.0]),  # (fx, fy), world frame
        "disturbance_torque": _vec3("axial"),
        "gait_phase": _swap2(),  # the phase mask I_p [left, right]
        "body_weight": _unchanged(1),
        "height_map": _height_map(*height_map),
    }


def frame_mirror(layout: dict[str, tuple[int, int]], components: dict[str, Map]) -> tuple[torch.Tensor, torch.Tensor]:
    """``(perm, sign)`` ``(D,)`` of one frame with ``layout`` (component -> ``(start, end)``)."""
    dim = max(end for _, end in layout.values())
    perm, sign = list(range(dim)), [1.0] * dim
    for key, (a, b) in layout.items():
        p, s = components[key]
        if len(p) != b - a:
            raise ValueError(f"mirror of {key!r} has {len(p)} entries, the layout {b - a}")
        perm[a:b] = [a + i for i in p]
        sign[a:b] = s
    if sorted(perm) != list(range(dim)):
        raise ValueError("layout does not tile its frame")
    return torch.tensor(perm), torch.tensor(sign)


class Mirror:
    """The left-right mirror of the observations and actions of one env config (``envs.config.EnvCfg``):
    its robot's joint map and its observation layout."""

    def __init__(self, cfg) -> None:
        robot, o = cfg.robot, cfg.observations
        robot.validate()
        self.joint_map: Map = (robot.mirror_perm(), [float(s) for s in robot.mirror_sign])
        """Signed permutation of the leg joints (action order)."""
        self.height_map_shape = (int(o.height_map_x[2]), int(o.height_map_y[2]))
        """(x points, y points) of the height scan."""
        components = _components(self.joint_map, self.height_map_shape)
        self.frames = {g: frame_mirror(lay, components) for g, lay in env_layout(cfg).group_frames().items()}
        """``(perm, sign)`` of one frame of each observation group."""
        self._stacked: dict[tuple[str, int, torch.device], tuple[torch.Tensor, torch.Tensor]] = {}
        self._actions: dict[torch.device, tuple[torch.Tensor, torch.Tensor]] = {}

    def group_mirror(self, group: str, dim: int, device: torch.device | str) -> tuple[torch.Tensor, torch.Tensor]:
        """``(perm, sign)`` ``(dim,)`` of observation group ``group`` stacked to ``dim`` (a multiple of its frame)."""
        key = (group, dim, torch.device(device))
        if key not in self._stacked:
            if group not in self.frames:
                raise KeyError(f"no mirror for observation group {group!r}; groups with one: {', '.join(self.frames)}")
            perm, sign = self.frames[group]
            d = perm.numel()
            if dim % d:
                raise ValueError(f"group {group!r}: width {dim} is not a stack of {d}-wide frames")
            k = dim // d
            perm = (perm[None, :] + d * torch.arange(k)[:, None]).reshape(-1)
            self._stacked[key] = perm.to(key[2]), sign.repeat(k).to(key[2])
        return self._stacked[key]

    def mirror_group(self, group: str, x: torch.Tensor) -> torch.Tensor:
        """Mirror image of observations ``x (..., D)`` of group ``group``."""
        perm, sign = self.group_mirror(group, x.shape[-1], x.device)
        return x[..., perm] * sign.to(x.dtype)

    def mirror_actions(self, a: torch.Tensor) -> torch.Tensor:
        """Mirror image of joint-target actions ``a (..., J)`` (offsets from the symmetric default pose)."""
        if a.device not in self._actions:
            p, s = self.joint_map
            self._actions[a.device] = torch.tensor(p, device=a.device), torch.tensor(s, device=a.device)
        perm, sign = self._actions[a.device]
        return a[..., perm] * sign.to(a.dtype)

    def mirror_obs(self, obs: TensorDict) -> TensorDict:
        """Every group of ``obs`` (batch ``(B,)``) mirrored."""
        mirrored = {k: self.mirror_group(k, v) for k, v in obs.items()}
        return TensorDict(mirrored, batch_size=obs.batch_size, device=obs.device)

    def check(self, env) -> None:
        """Raise ``ValueError`` where ``env`` breaks the mirror's assumptions: a height scan not
        symmetric about the base's x axis, or a default pose that is not its own mirror image (the
        actions are offsets from it)."""
        (y0, y1, ny), nx = env.cfg.observations.height_map_y, env.cfg.observations.height_map_x[2]
        if abs(y0 + y1) > 1e-9:
            raise ValueError(
                f"the mirror needs a height scan symmetric in y; observations.height_map_x/y give "
                f"{nx} x {ny} points over y in [{y0}, {y1}]"
            )
        q0 = env.default_dof_pos.reshape(-1, env.num_actions)[0].cpu()
        if not torch.allclose(self.mirror_actions(q0), q0):
            raise ValueError(f"the mirror needs a left-right symmetric default pose, got {q0.tolist()}")


@functools.cache
def default_mirror() -> Mirror:
    """The mirror of the default config: the ``EnvCfg`` defaults on the CASBOT SE (imported here, so
    that the module itself holds no robot)."""
    from envs.robots.casbot_se import casbot_se_cfg

    return Mirror(EnvCfg(robot=casbot_se_cfg()))


_MIRRORS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_CHECKED: weakref.WeakSet = weakref.WeakSet()


def mirror_of(env) -> Mirror:
    """The mirror of ``env``'s config (built once per env)."""
    if env not in _MIRRORS:
        _MIRRORS[env] = Mirror(env.cfg)
    return _MIRRORS[env]


def joint_mirror() -> Map:
    """Signed permutation of the CASBOT SE's leg joints: ``mirrored[i] = sign[i] * q[perm[i]]``."""
    return default_mirror().joint_map


def group_mirror(group: str, dim: int, device: torch.device | str) -> tuple[torch.Tensor, torch.Tensor]:
    """``(perm, sign)`` ``(dim,)`` of the default config's observation group ``group`` stacked to ``dim``."""
    return default_mirror().group_mirror(group, dim, device)


def mirror_group(group: str, x: torch.Tensor) -> torch.Tensor:
    """Mirror image of observations ``x (..., D)`` of group ``group`` (the default config's layout)."""
    return default_mirror().mirror_group(group, x)


def mirror_actions(a: torch.Tensor) -> torch.Tensor:
    """Mirror image of the CASBOT SE's joint-target actions ``a (..., J)``."""
    return default_mirror().mirror_actions(a)


def mirror_obs(obs: TensorDict) -> TensorDict:
    """Every group of ``obs`` (batch ``(B,)``, the default config's layout) mirrored."""
    return default_mirror().mirror_obs(obs)


def check_env(env) -> None:
    """Raise ``ValueError`` where ``env``'s config breaks the mirror's assumptions (``Mirror.check``)."""
    mirror_of(env).check(env)


def mirror_augment(
    env=None, obs: TensorDict | None = None, actions: torch.Tensor | None = None
) -> tuple[TensorDict | None, torch.Tensor | None]:
    """rsl-rl's ``data_augmentation_func``: ``obs`` ``(B, ...)`` -> ``(2B, ...)`` (originals, then
    mirror images), the same for ``actions`` ``(B, J)``; ``None`` stays ``None``. The maps are
    ``env``'s (checked once by :func:`check_env`), the default config's where ``env`` is None."""
    if env is None:
        mirror = default_mirror()
    else:
        mirror = mirror_of(env)
        if env not in _CHECKED:
            mirror.check(env)
            _CHECKED.add(env)
    obs_aug = None if obs is None else torch.cat([obs, mirror.mirror_obs(obs)], dim=0)
    act_aug = None if actions is None else torch.cat([actions, mirror.mirror_actions(actions)], dim=0)
    return obs_aug, act_aug
