"""The robot in native MuJoCo (the ``mujoco`` C library, CPU) for sim2sim: model, terrain, sensors.

:func:`build_model` loads the robot's MJCF, sets the actuator table of ``policy.json`` on its
position servos (kp, kd, torque limit) and joints (armature), so the run never depends on the
MJCF's own gains, adds a floor (a plane, or a heightfield course with a slope or stairs) and the
sensors a robot has: an encoder (position, velocity) per joint and an IMU (orientation quaternion,
gyro) at the layout's IMU site. :class:`SimRobot` steps it at the layout's physics step and control
decimation and reports the simulator's truth for the sim2sim report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from deploy.observations import SensorReading, euler_xyz, world_to_base
from deploy.spec import DeployError, PolicySpec

TERRAINS = ("flat", "slope", "stairs")
SPAWN_LIFT = 0.02
"""The robot starts in its standing keyframe this far [m] above the ground (it settles on its feet)."""
TERRAIN_GROUP = 0
"""Geom group of the floor: the only group the height-map rays see (the robot's geoms are in others)."""
HFIELD_RES = 0.1
"""Heightfield sample spacing [m] (the training terrain's)."""


@dataclass
class SceneCfg:
    """The floor: ``terrain`` "flat" (a plane), "slope" or "stairs" (a heightfield along +x, flat
    for the first ``start_x`` metres, where the robot starts at the origin facing +x)."""

    terrain: str = "flat"
    slope_deg: float = 8.0
    """Incline of the slope [deg]."""
    slope_length: float = 3.0
    """Horizontal length of the incline [m]; flat beyond it."""
    step_height: float = 0.06
    """Riser of each stair [m]."""
    step_depth: float = 0.3
    """Tread of each stair [m]."""
    num_steps: int = 8
    start_x: float = 1.5
    friction: float | None = None
    """Contact friction of the floor and the robot's collision geoms (None: the layout's nominal)."""


def course_profile(cfg: SceneCfg, x: np.ndarray) -> np.ndarray:
    """Floor height ``(len(x),)`` [m] along the course at positions ``x`` [m]."""
    u = np.asarray(x, dtype=np.float64) - cfg.start_x
    if cfg.terrain == "slope":
        return np.tan(math.radians(cfg.slope_deg)) * np.clip(u, 0.0, cfg.slope_length)
    if cfg.terrain == "stairs":
        return cfg.step_height * np.clip(np.floor(u / cfg.step_depth) + 1.0, 0.0, cfg.num_steps)
    return np.zeros_like(u)


def _add_floor(s: mujoco.MjSpec, cfg: SceneCfg, friction: float) -> None:
    tex = s.add_texture()
    tex.name, tex.type, tex.builtin = "floor_grid", mujoco.mjtTexture.mjTEXTURE_2D, mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    tex.rgb1, tex.rgb2, tex.width, tex.height = [0.55, 0.6, 0.65], [0.4, 0.45, 0.5], 256, 256
    mat = s.add_material()
    mat.name, mat.texrepeat, mat.texuniform = "floor_grid", [2.0, 2.0], True
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_grid"
    g = s.worldbody.add_geom()
    g.name = "floor"
    if cfg.terrain == "flat":
        g.type, g.size = mujoco.mjtGeom.mjGEOM_PLANE, [0.0, 0.0, 0.05]
    else:
        x0, x1 = -3.0, cfg.start_x + max(cfg.slope_length, cfg.num_steps * cfg.step_depth) + 6.0
        y0, y1 = -3.0, 3.0
        xs = np.arange(x0, x1 + 1e-9, HFIELD_RES)
        ys = np.arange(y0, y1 + 1e-9, HFIELD_RES)
        h = np.tile(course_profile(cfg, xs), (len(ys), 1))  # (rows: y, cols: x)
        top = max(float(h.max()), 1e-3)
        hf = s.add_hfield()
        hf.name, hf.nrow, hf.ncol = "course", len(ys), len(xs)
        hf.size = [(xs[-1] - xs[0]) / 2, (ys[-1] - ys[0]) / 2, top, 0.5]
        hf.userdata = (h / top).astype(np.float32).reshape(-1).tolist()
        g.type, g.hfieldname = mujoco.mjtGeom.mjGEOM_HFIELD, "course"
        g.pos = [(xs[0] + xs[-1]) / 2, (ys[0] + ys[-1]) / 2, 0.0]
    g.group, g.material = TERRAIN_GROUP, "floor_grid"
    light = s.worldbody.add_light()  # for --video and the viewer; no effect on the physics
    light.type, light.dir, light.pos = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, [-0.3, 0.3, -1.0], [0.0, 0.0, 5.0]
    light.diffuse, light.ambient = [0.7, 0.7, 0.7], [0.25, 0.25, 0.25]
    g.contype, g.conaffinity, g.condim = 0, 1, 3
    g.friction = [friction, 0.005, 0.0001]


def _sensor(s: mujoco.MjSpec, name: str, kind, objtype, objname: str) -> None:
    e = s.add_sensor()
    e.name, e.type, e.objtype, e.objname = name, kind, objtype, objname


def _set_actuators(s: mujoco.MjSpec, spec: PolicySpec) -> None:
    """The layout's kp, kd, torque limit and armature on the MJCF's position servos and joints."""
    by_joint = {a.target: a for a in s.actuators if a.trntype == mujoco.mjtTrn.mjTRN_JOINT}
    for a in spec.actuators:
        act, joint = by_joint.get(a.joint), s.joint(a.joint)
        if act is None or joint is None:
            raise DeployError(f"the MJCF has no joint {a.joint!r} driven by an actuator (policy.json actuators)")
        if act.gaintype != mujoco.mjtGain.mjGAIN_FIXED or act.biastype != mujoco.mjtBias.mjBIAS_AFFINE:
            raise DeployError(f"the MJCF's actuator of {a.joint!r} is not a position servo")
        act.gainprm[0] = a.kp
        act.biasprm[0], act.biasprm[1], act.biasprm[2] = 0.0, -a.kp, -a.kd
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-a.torque_limit, a.torque_limit]
        joint.armature = a.armature


def build_model(spec: PolicySpec, cfg: SceneCfg, mjcf: str | Path | None = None) -> mujoco.MjModel:
    """The compiled scene: robot (``mjcf``, default the layout's) with the layout's actuator table,
    encoder and IMU sensors, and the floor of ``cfg``, at the layout's physics step."""
    if cfg.terrain not in TERRAINS:
        raise DeployError(f"terrain must be one of {', '.join(TERRAINS)}, got {cfg.terrain!r}")
    path = Path(mjcf) if mjcf is not None else spec.mjcf_path()
    if not path.is_file():
        raise DeployError(f"robot MJCF {path} not found (policy.json robot.mjcf; or pass --mjcf)")
    friction = spec.friction if cfg.friction is None else cfg.friction
    if not friction > 0:
        raise DeployError(f"friction must be > 0, got {friction}")
    try:
        s = mujoco.MjSpec.from_file(str(path))
        _set_actuators(s, spec)
        for j in spec.joints:
            _sensor(s, f"encoder_pos/{j}", mujoco.mjtSensor.mjSENS_JOINTPOS, mujoco.mjtObj.mjOBJ_JOINT, j)
            _sensor(s, f"encoder_vel/{j}", mujoco.mjtSensor.mjSENS_JOINTVEL, mujoco.mjtObj.mjOBJ_JOINT, j)
        _sensor(s, "imu_quat", mujoco.mjtSensor.mjSENS_FRAMEQUAT, mujoco.mjtObj.mjOBJ_SITE, spec.imu_site)
        _sensor(s, "imu_gyro", mujoco.mjtSensor.mjSENS_GYRO, mujoco.mjtObj.mjOBJ_SITE, spec.imu_site)
        _add_floor(s, cfg, friction)
        model = s.compile()
    except ValueError as e:  # MjSpec parse and compile errors
        raise DeployError(f"robot MJCF {path}: {e}") from e
    model.opt.timestep = spec.sim_dt
    if cfg.terrain != "flat":
        # MuJoCo's native convex collision gives the foot spheres contacts on the sides of the
        # heightfield's prisms (centimetres deep, tens of kN, falls on its flat parts); libccd's
        # MPR keeps them on the surface
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_NATIVECCD
    contact = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    model.geom_friction[contact, 0] = friction  # the pair's friction, whichever geom's priority wins
    return model


class SimRobot:
    """One robot in a native MuJoCo scene: sensors in, PD targets out, ``decimation`` physics steps
    per control step. The ``truth`` methods read the simulator's state (for the report only)."""

    def __init__(self, model: mujoco.MjModel, spec: PolicySpec):
        self.model, self.spec = model, spec
        self.data = mujoco.MjData(model)
        m = model
        try:
            self.key = m.key(spec.keyframe).id
            self.base = m.body(spec.base_body).id
            joints = [m.joint(j).id for j in spec.joints]
            sensor = lambda name: int(m.sensor_adr[m.sensor(name).id])  # noqa: E731
            self._enc_pos = [sensor(f"encoder_pos/{j}") for j in spec.joints]
            self._enc_vel = [sensor(f"encoder_vel/{j}") for j in spec.joints]
            self._quat, self._gyro = sensor("imu_quat"), sensor("imu_gyro")
            self._feet = [sensor(n) for n in spec.foot_touch]
            self._base_touch = [sensor(n) for n in spec.base_touch]
        except KeyError as e:
            raise DeployError(f"the robot model lacks {e} named in policy.json") from e
        act = {
            int(m.actuator_trnid[i, 0]): i for i in range(m.nu) if m.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
        }
        self.actuator_ids = np.array([act[j] for j in joints])
        jnt = int(m.body_jntadr[self.base])
        self._qadr, self._vadr = int(m.jnt_qposadr[jnt]), int(m.jnt_dofadr[jnt])
        self.mass = float(m.body_mass.sum())
        self.weight = self.mass * float(np.linalg.norm(m.opt.gravity))
        """Body weight [N]."""
        self.torque_limit = np.array([a.torque_limit for a in spec.actuators])
        self.friction = float(m.geom_friction[m.geom("floor").id, 0])
        """Contact friction coefficient (the floor's and the robot's alike, ``build_model``)."""
        self._group = np.zeros(6, dtype=np.uint8)
        self._group[TERRAIN_GROUP] = 1
        self._geomid = np.zeros(1, dtype=np.int32)
        self.reset()

    def reset(self, xy: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0) -> None:
        """Standing keyframe at ``xy`` facing ``yaw``, ``SPAWN_LIFT`` above the ground, at rest."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self.key)
        mujoco.mj_kinematics(m, d)  # the floor's pose, for the ray cast below
        q = self._qadr
        d.qpos[q : q + 2] = xy
        d.qpos[q + 2] += self.ground_height(xy) + SPAWN_LIFT
        d.qpos[q + 3 : q + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        d.qvel[:] = 0.0
        d.ctrl[self.actuator_ids] = self.spec.default_joint_pos
        mujoco.mj_forward(m, d)
        self._keep_applied()

    def read_sensors(self) -> SensorReading:
        """What the robot measures: the joint encoders and the IMU (the sensors at the current state)."""
        sd = self.data.sensordata
        return SensorReading(
            joint_pos=sd[self._enc_pos].copy(),
            joint_vel=sd[self._enc_vel].copy(),
            imu_quat=sd[self._quat : self._quat + 4].copy(),
            imu_gyro=sd[self._gyro : self._gyro + 3].copy(),
        )

    def step(self, targets: np.ndarray, wrench: np.ndarray | None = None, substeps: int | None = None) -> None:
        """Hold the PD targets ``(J,)`` [rad] (and a base wrench ``(6,)``, world force and torque at the
        base's centre of mass) for one control step (``substeps`` physics steps, default the
        layout's decimation), then update the sensors to the new state."""
        m, d = self.model, self.data
        d.ctrl[self.actuator_ids] = targets
        d.xfrc_applied[self.base] = 0.0 if wrench is None else wrench
        for _ in range(self.spec.decimation if substeps is None else substeps):
            mujoco.mj_step(m, d)
        self._keep_applied()  # mj_step evaluated them at the start of its step: what acted during it
        mujoco.mj_forward(m, d)  # the sensors of the state just reached

    def _keep_applied(self) -> None:
        self._feet_applied = self.data.sensordata[self._feet].copy()
        self._tau_applied = self.data.actuator_force[self.actuator_ids].copy()

    # ------------------------------------------------------------------ simulator truth (report)
    def ground_height(self, xy) -> float:
        """Floor height [m] under ``xy`` (a ray cast; -inf beyond the floor)."""
        top = 100.0
        d = mujoco.mj_ray(
            self.model,
            self.data,
            np.array([xy[0], xy[1], top]),
            np.array([0.0, 0.0, -1.0]),
            self._group,
            1,
            -1,
            self._geomid,
        )
        return top - d if d >= 0 else -math.inf

    def base_quat(self) -> np.ndarray:
        return self.data.qpos[self._qadr + 3 : self._qadr + 7].copy()

    def base_pos(self) -> np.ndarray:
        return self.data.qpos[self._qadr : self._qadr + 3].copy()

    def base_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Base linear and angular velocity ``(3,), (3,)`` in the base frame."""
        v = world_to_base(self.base_quat(), self.data.qvel[self._vadr : self._vadr + 3])
        return v, self.data.qvel[self._vadr + 3 : self._vadr + 6].copy()

    def foot_forces(self) -> np.ndarray:
        """Touch force of each foot during the last physics step ``(F,)`` [N] (as the training env reads it)."""
        return self._feet_applied.copy()

    def torques(self) -> np.ndarray:
        """Actuator torque of each joint during the last physics step ``(J,)`` [Nm] (after the torque limit)."""
        return self._tau_applied.copy()

    def fallen(self) -> bool:
        """The training env's fall: base too low above the floor, tilted too far, or pelvis contact."""
        s = self.spec
        pos = self.base_pos()
        roll, pitch, _ = euler_xyz(self.base_quat())
        low = pos[2] - self.ground_height(pos[:2]) < s.min_base_height
        touch = float(self.data.sensordata[self._base_touch].sum()) > s.base_contact_force
        return bool(low or abs(roll) > s.max_tilt or abs(pitch) > s.max_tilt or touch)
