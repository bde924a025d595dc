"""The policy input built on the deploy side, from ``policy.json`` alone (numpy, no torch).

A student's input is the history of proprioceptive frames: what a robot measures (joint encoders,
IMU quaternion and gyro, as a :class:`SensorReading`), the command, the gait clock and the last
action. A teacher adds its privileged frame: base velocity, friction, contacts, the push, the
body weight and a height map. No robot measures those, so :class:`SimPrivilegedFrame` reads them
from a MuJoCo simulation: it is for simulation only.

Every frame follows its layout in ``policy.json`` (component slices, scales, offsets, clips);
histories are oldest first and filled with the first frame after a reset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deploy.spec import DeployError, FrameLayout, PolicySpec

PHASE_EPS = 1e-5
"""A gait phase this close below a double-support window's start counts as inside it (rounding)."""


@dataclass
class SensorReading:
    """What the robot's sensors report at one control step."""

    joint_pos: np.ndarray
    """``(J,)`` encoder positions [rad], in the layout's joint order."""
    joint_vel: np.ndarray
    """``(J,)`` encoder velocities [rad/s]."""
    imu_quat: np.ndarray
    """``(4,)`` base orientation in the world, ``(w, x, y, z)``."""
    imu_gyro: np.ndarray
    """``(3,)`` base angular velocity in the base frame [rad/s]."""


# ----------------------------------------------------------------------------- kinematics and gait
def euler_xyz(quat: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw ``(3,)`` [rad] of a ``(w, x, y, z)`` quaternion (z-y-x intrinsic)."""
    w, x, y, z = (float(v) for v in quat)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(min(1.0, max(-1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def world_to_base(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate a world vector ``v (3,)`` into the frame of ``quat (4,)`` ``(w, x, y, z)``: ``R^T v``."""
    w, u = float(quat[0]), np.asarray(quat[1:4], dtype=np.float64)
    t = 2.0 * np.cross(u, v)
    return v - w * t + np.cross(u, t)


def gait_phase(step: int, dt: float, cycle_time: float) -> float:
    """Phase in [0, 1) after ``step`` control steps of ``dt`` since the reset."""
    return (step * dt / cycle_time) % 1.0


def policy_phase(step: int, command: np.ndarray, dt: float, cycle_time: float, still_command: float) -> float:
    """The gait phase the policy reads at ``step``: :func:`gait_phase`, or 0 (held there) while
    ``command (3,)`` has a planar norm and a |yaw rate| both ``<= still_command`` (``policy.json``
    ``observations.gait.still_command``; 0: the clock always runs)."""
    if still_command > 0:
        c = np.asarray(command, dtype=np.float64)
        if math.hypot(c[0], c[1]) <= still_command and abs(c[2]) <= still_command:
            return 0.0
    return gait_phase(step, dt, cycle_time)


def gait_clock(phase: float) -> np.ndarray:
    """``(sin 2 pi p, cos 2 pi p)``."""
    a = 2.0 * math.pi * phase
    return np.array([math.sin(a), math.cos(a)])


def stance_mask(phase: float, ds_fraction: float) -> np.ndarray:
    """Desired stance ``(2,)`` (left, right): left stands in ``[0, 0.5)``, right in ``[0.5, 1)``, both
    in the two double-support windows of ``ds_fraction / 2`` each, centred on phases 0 and 0.5."""
    h = ds_fraction / 4.0
    double = (phase + h + PHASE_EPS) % 0.5 < 2.0 * h
    return np.array([float(phase < 0.5 or double), float(phase >= 0.5 or double)])


# ----------------------------------------------------------------------------- frames and histories
def clean(frame: np.ndarray, clip: float) -> np.ndarray:
    """NaN -> 0, then clip to ``+-clip``."""
    return np.clip(np.nan_to_num(frame, nan=0.0, posinf=clip, neginf=-clip), -clip, clip)


class FrameHistory:
    """The last ``frames`` frames of ``size`` entries, oldest first; the first push after a reset
    fills every frame with it."""

    def __init__(self, frames: int, size: int):
        self.frames, self.size = frames, size
        self.buf = np.zeros(frames * size)
        self._empty = True

    def reset(self) -> None:
        self._empty = True

    def push(self, frame: np.ndarray) -> np.ndarray:
        """Append ``frame (size,)``; returns the history ``(frames * size,)`` (a view: copy to keep)."""
        if self._empty:
            self.buf[:] = np.tile(frame, self.frames)
            self._empty = False
        else:
            self.buf[: -self.size] = self.buf[self.size :]
            self.buf[-self.size :] = frame
        return self.buf


def _assemble(layout: FrameLayout, raw: dict[str, np.ndarray], clip: float) -> np.ndarray:
    out = np.zeros(layout.size)
    for name, comp in layout.components.items():
        if name not in raw:
            raise DeployError(f"policy.json: {layout.name} component {name!r} is not one this deploy side can build")
        value = np.asarray(raw[name], dtype=np.float64).reshape(-1)
        if value.shape != (comp.size,):
            raise DeployError(
                f"policy.json: {layout.name} component {name!r} spans {comp.size} entries; its source has {value.size}"
            )
        out[comp.start : comp.end] = comp.encode(value)
    return clean(out, clip)


class ProprioFrame:
    """The proprioceptive frame from a :class:`SensorReading`, the command, the last action and the
    gait clock (what a robot has)."""

    def __init__(self, spec: PolicySpec, frame: str = "proprio"):
        self.spec = spec
        self.layout = spec.frames[frame]

    def raw(self, reading: SensorReading, command: np.ndarray, last_action: np.ndarray, step: int) -> dict:
        """The physical value of every component this side knows, by name (before scales and offsets)."""
        s = self.spec
        return {
            "clock": gait_clock(policy_phase(step, command, s.dt, s.cycle_time, s.still_command)),
            "command": command,
            "last_actions": last_action,
            "dof_pos": reading.joint_pos,
            "dof_vel": reading.joint_vel,
            "base_ang_vel": reading.imu_gyro,
            "euler": euler_xyz(reading.imu_quat),
        }

    def __call__(self, reading: SensorReading, command: np.ndarray, last_action: np.ndarray, step: int) -> np.ndarray:
        """``(size,)`` frame of control step ``step`` since the reset (0 at the first observation)."""
        return _assemble(self.layout, self.raw(reading, command, last_action, step), self.spec.clip)


class SimPrivilegedFrame:
    """SIMULATION ONLY: a teacher's privileged frame, read from a simulator's truth.

    ``sim`` (a ``deploy.scene.SimRobot``) gives the base pose and velocity, the foot touch forces,
    the total mass, the contact friction and the floor height under a point (a MuJoCo ray cast,
    ``mujoco.mj_ray``), sampled at the layout's height-map grid turned with the base's yaw. A real
    robot measures none of this: students, whose input is proprioceptive only, are what deploys.
    """

    def __init__(self, spec: PolicySpec, sim, frame: str = "privileged"):
        self.spec, self.sim = spec, sim
        self.layout = spec.frames[frame]
        gx = np.linspace(*spec.height_map_x[:2], spec.height_map_x[2])
        gy = np.linspace(*spec.height_map_y[:2], spec.height_map_y[2])
        mx, my = np.meshgrid(gx, gy, indexing="ij")
        self.points = np.stack([mx.reshape(-1), my.reshape(-1)], axis=-1)  # (P, 2), x-major

    def height_map(self) -> np.ndarray:
        """Base height above the floor at the grid points ``(P,)`` [m] (the grid turned by the yaw)."""
        pos = self.sim.base_pos()
        yaw = euler_xyz(self.sim.base_quat())[2]
        c, s = math.cos(yaw), math.sin(yaw)
        px = c * self.points[:, 0] - s * self.points[:, 1] + pos[0]
        py = s * self.points[:, 0] + c * self.points[:, 1] + pos[1]
        ground = np.array([self.sim.ground_height((x, y)) for x, y in zip(px, py, strict=True)])
        return pos[2] - ground

    def raw(
        self,
        action: np.ndarray,
        prev_action: np.ndarray,
        step: int,
        first: bool,
        wrench: np.ndarray,
        command: np.ndarray,
    ) -> dict:
        """The physical value of every component, by name (before scales and offsets); ``command (3,)``
        stops the gait clock where the policy was trained so (``policy_phase``)."""
        s, sim = self.spec, self.sim
        contact = (sim.foot_forces() > s.contact_threshold).astype(np.float64) * (not first)
        return {
            "action_diff": action - prev_action,
            "base_lin_vel": sim.base_velocity()[0],
            "friction": [sim.friction],
            "contact_phase": contact,
            "disturbance_force": wrench[0:2],
            "disturbance_torque": wrench[3:6],
            "gait_phase": stance_mask(policy_phase(step, command, s.dt, s.cycle_time, s.still_command), s.ds_fraction),
            "body_weight": [sim.mass],
            "height_map": self.height_map(),
        }

    def __call__(
        self, action, prev_action, step: int, first: bool, wrench: np.ndarray, command: np.ndarray
    ) -> np.ndarray:
        """``(size,)`` frame; ``first``: the first observation after a reset (no contact counted yet)."""
        return _assemble(self.layout, self.raw(action, prev_action, step, first, wrench, command), self.spec.clip)


class PolicyInput:
    """The whole policy input ``(input_size,)``: each input group's history, concatenated in order.

    Call :meth:`reset` at a (re)start, :meth:`sent` with every action sent to the robot, and
    :meth:`observe` once per control step before the policy runs.
    """

    def __init__(self, spec: PolicySpec, privileged: SimPrivilegedFrame | None = None):
        self.spec = spec
        self.proprio = ProprioFrame(spec)
        needs = spec.simulation_only
        if needs and privileged is None:
            raise DeployError(
                f"{spec.path.name}: this policy reads a simulation-only frame ({spec.describe_inputs()}): a teacher; "
                "deploy a student, or run it in simulation (deploy.sim2sim)"
            )
        unknown = sorted({g.frame for g in spec.inputs} - {"proprio", "privileged"})
        if unknown:
            raise DeployError(f"{spec.path.name}: input frames {unknown} are not ones this deploy side can build")
        self.privileged = privileged if any(g.frame == "privileged" for g in spec.inputs) else None
        self.histories = [FrameHistory(g.frames, spec.frames[g.frame].size) for g in spec.inputs]
        self.reset()

    def reset(self) -> None:
        n = self.spec.num_actions
        self.action, self.prev_action = np.zeros(n), np.zeros(n)
        self.step, self.first = 0, True
        for h in self.histories:
            h.reset()

    def sent(self, action: np.ndarray) -> None:
        """Record the (clipped) action sent this control step; the next observation is one step later."""
        self.prev_action, self.action = self.action, np.asarray(action, dtype=np.float64).copy()
        self.step += 1
        self.first = False

    def observe(self, reading: SensorReading, command: np.ndarray, wrench: np.ndarray | None = None) -> np.ndarray:
        """``(input_size,)`` float32 for the command ``(3,)``; ``wrench`` (the push on the base during
        the last step, world force and torque ``(6,)``) feeds the simulation-only frame of a teacher."""
        frames = {}
        if any(g.frame == "proprio" for g in self.spec.inputs):
            frames["proprio"] = self.proprio(reading, command, self.action, self.step)
        if self.privileged is not None:
            w = np.zeros(6) if wrench is None else wrench
            frames["privileged"] = self.privileged(self.action, self.prev_action, self.step, self.first, w, command)
        parts = [h.push(frames[g.frame]) for g, h in zip(self.spec.inputs, self.histories, strict=True)]
        return np.concatenate(parts).astype(np.float32)
