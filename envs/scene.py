"""The simulated scene: the robot's MJCF with its actuator table, plus the terrain, compiled.

The robot (``envs.robots``) knows its own model; the terrain (``envs.terrain``) its heights; this
module puts them into one ``mujoco.MjModel`` for ``envs.sim.Simulation``.
"""

from __future__ import annotations

import mujoco
import numpy as np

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
