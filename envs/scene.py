"""The simulated scene: the robot's MJCF with its actuator table, plus the terrain, compiled.

The robot (``envs.robots``) knows its own model; the terrain (``envs.terrain``) its heights; this
module puts them into one ``mujoco.MjModel`` for ``envs.sim.Simulation``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from envs.robots.actuators import apply_actuators, derived_actuators
from envs.robots.base import RobotCfg, check_model
from envs.terrain import Terrain


def build_model(robot: RobotCfg, terrain: Terrain, static_friction: float = 0.6, actuators=None) -> mujoco.MjModel:
    """The robot's MJCF plus the terrain (heightfield, or a plane for the flat variant), compiled.

    ``static_friction`` is the nominal terrain friction (environment table: 0.6). The robot's geoms
    carry ``priority="1"`` in the MJCF, so MuJoCo takes their friction for every robot-terrain
    contact; the env writes the sampled friction (domain randomization) on robot and terrain geoms
    alike. ``actuators`` (an ``envs.robots.actuators.ActuatorTable``; default: the derived table)
    sets the leg servos' gains, torque limits and the joints' armature. The model is checked
    (``envs.robots.base.check_model``).
    """
    robot.validate()
    path = robot.mjcf_path
    if not path.is_file():
        raise ValueError(f"robot {robot.name!r}: MJCF {path} not found (robot.mjcf)")
    spec = mujoco.MjSpec.from_file(str(path))
    apply_actuators(spec, robot, actuators if actuators is not None else derived_actuators(robot))
    world = spec.worldbody
    if terrain.cfg.kind == "flat":
        g = world.add_geom()
        g.name = "terrain"
        g.type = mujoco.mjtGeom.mjGEOM_PLANE
        g.size = [0, 0, 0.05]
        g.pos = [terrain.size_x / 2, terrain.size_y / 2, 0.0]
        _terrain_contact(g, static_friction)
    else:
        tiles = terrain.mujoco_hfields()  # see TerrainCfg.hfield_tile_blocks
        for i, (data, size, pos, nrow, ncol) in enumerate(tiles):
            name = "terrain" if len(tiles) == 1 else f"terrain_{i}"
            hf = spec.add_hfield()
            hf.name = name
            hf.nrow, hf.ncol = nrow, ncol
            hf.size = size
            hf.userdata = data.astype(np.float32).tolist()
            g = world.add_geom()
            g.name = name
            g.type = mujoco.mjtGeom.mjGEOM_HFIELD
            g.hfieldname = name
            g.pos = pos
            _terrain_contact(g, static_friction)
    mjm = spec.compile()
    check_model(robot, mjm)
    return mjm


def _terrain_contact(g, static_friction: float) -> None:
    g.contype = 0
    g.conaffinity = 1
    g.condim = 3
    g.friction = [static_friction, 0.005, 0.0001]
    g.rgba = [0.55, 0.6, 0.65, 1.0]


@dataclass
class SceneIndex:
    """Model indices of the robot's parts in a compiled scene, as tensors on the env's device."""

    leg_qpos_ids: torch.Tensor
    """``(J,)`` qpos addresses of the leg joints, in action order."""
    leg_dof_ids: torch.Tensor
    """``(J,)`` dof addresses of the leg joints."""
    leg_dof_slice: slice | None
    """The leg dofs as a slice when they are contiguous (views instead of gathers)."""
    base_body_id: int
    foot_site_ids: torch.Tensor
    foot_touch_adr: torch.Tensor
    """``(2,)`` sensordata addresses of the foot touch sensors."""
    collision_touch_adr: torch.Tensor
    termination_touch_adr: torch.Tensor
    contact_geom_ids: torch.Tensor
    """Every geom that collides (friction randomization writes them all)."""
    default_dof_pos: torch.Tensor
    """Default pose of the leg joints [rad], ``(J,)``."""
    action_scale: torch.Tensor
    """Joint-target offset per action unit [rad], ``(J,)``."""
    default_qpos: torch.Tensor
    """The standing keyframe's ``qpos``."""
    base_inertia: torch.Tensor
    """``(3,)`` principal inertia of the base body [kg m^2]."""


def scene_index(m: mujoco.MjModel, robot: RobotCfg, action_scale, device) -> SceneIndex:
    """The :class:`SceneIndex` of ``robot`` in the compiled model ``m``; ``action_scale`` per joint."""
    qadr = [m.jnt_qposadr[m.joint(j).id] for j in robot.joints]
    vadr = [int(m.jnt_dofadr[m.joint(j).id]) for j in robot.joints]
    contiguous = vadr == list(range(vadr[0], vadr[0] + len(vadr)))

    def adr(names) -> torch.Tensor:
        return torch.tensor([int(m.sensor_adr[m.sensor(s).id]) for s in names], device=device)

    base = m.body(robot.base_body).id
    f32 = dict(dtype=torch.float32, device=device)
    return SceneIndex(
        leg_qpos_ids=torch.tensor(qadr, device=device),
        leg_dof_ids=torch.tensor(vadr, device=device),
        leg_dof_slice=slice(vadr[0], vadr[0] + len(vadr)) if contiguous else None,
        base_body_id=base,
        foot_site_ids=torch.tensor([m.site(s).id for s in robot.foot_sites], device=device),
        foot_touch_adr=adr(robot.foot_touch),
        collision_touch_adr=adr(robot.collision_touch),
        termination_touch_adr=adr(robot.termination_touch),
        contact_geom_ids=torch.tensor(
            [i for i in range(m.ngeom) if m.geom_contype[i] or m.geom_conaffinity[i]], device=device
        ),
        default_dof_pos=torch.tensor(robot.default_joint_pos, **f32),
        action_scale=torch.as_tensor(action_scale, **f32),
        default_qpos=torch.as_tensor(m.key_qpos[m.key(robot.keyframe).id], **f32),
        base_inertia=torch.as_tensor(m.body_inertia[base], **f32),
    )
