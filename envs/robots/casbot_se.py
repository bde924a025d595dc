"""CASBOT SE robot description for the env: file, joint order, default pose, model assembly."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from envs.terrain import Terrain

ROBOT_XML = Path(__file__).resolve().parents[2] / "resources" / "robots" / "casbot_se" / "casbot_se.xml"

LEG_JOINTS = (
    "left_hip_yaw",
    "left_hip_roll",
    "left_hip_pitch",
    "left_knee",
    "left_ankle_pitch",
    "left_ankle_roll",
    "right_hip_yaw",
    "right_hip_roll",
    "right_hip_pitch",
    "right_knee",
    "right_ankle_pitch",
    "right_ankle_roll",
)
"""Actuated joints, in action order (== actuator order in the MJCF)."""

DEFAULT_JOINT_POS = np.array([0.0, 0.0, -0.25, 0.5, -0.25, 0.0] * 2, dtype=np.float32)
"""Default standing pose [rad] (the MJCF keyframe "stand")."""

BASE_BODY = "base_link"
FOOT_BODIES = ("left_foot", "right_foot")
FOOT_SITES = ("left_sole", "right_sole")
FOOT_TOUCH = ("left_foot_touch", "right_foot_touch")
"""Touch sensors of the feet (contact detection I_d and contact forces)."""
COLLISION_TOUCH = ("pelvis_touch", "left_knee_touch", "right_knee_touch", "left_shin_touch", "right_shin_touch")
"""Touch sensors of non-foot collision geoms (collision penalty)."""
TERMINATION_TOUCH = ("pelvis_touch",)
"""Touch sensors whose contact ends an episode (base contact)."""
FOOT_GEOM_PREFIXES = ("left_foot_col", "right_foot_col")


def build_model(terrain: Terrain, static_friction: float = 0.6) -> mujoco.MjModel:
    """Robot MJCF plus the terrain (heightfield, or a plane for the flat variant), compiled.

    ``static_friction`` is the nominal terrain friction (environment table: 0.6); the robot's
    geoms carry friction 1.0 and MuJoCo takes the max of the pair, so the sampled robot friction
    (domain randomization) sets the contact friction.
    """
    spec = mujoco.MjSpec.from_file(str(ROBOT_XML))
    world = spec.worldbody
    if terrain.cfg.kind == "flat":
        g = world.add_geom()
        g.name = "terrain"
        g.type = mujoco.mjtGeom.mjGEOM_PLANE
        g.size = [0, 0, 0.05]
        g.pos = [terrain.size_x / 2, terrain.size_y / 2, 0.0]
        _terrain_contact(g, static_friction)
        return spec.compile()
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
    return spec.compile()


def _terrain_contact(g, static_friction: float) -> None:
    g.contype = 0
    g.conaffinity = 1
    g.condim = 3
    g.friction = [static_friction, 0.005, 0.0001]
    g.rgba = [0.55, 0.6, 0.65, 1.0]
