"""``policy.json``: everything a deployment needs besides the network, written next to ``policy.onnx``.

``play.py --export`` writes it from the env the policy was trained in (:func:`layout_from_env`);
the deploy side reads it (:func:`load_spec`) and never hard-codes a scale, an index or a gain.

Sections:

- ``policy``: the ONNX file, its input/output names, ``input_size`` and ``num_actions``, and
  ``inputs``: the observation groups concatenated into the input, in order, each a history of
  ``frames`` copies of one frame layout, oldest frame first; after a reset every frame of a
  history holds the first observation.
- ``observations``: the frame layouts (``proprio``: what a robot measures; ``privileged``:
  simulation-only, teachers), each a list of named components ``[start, end)`` whose value is
  ``(raw - offset) * scale`` (scalars or one value per entry), then clipped to ``+-clip`` where
  the component has one; every frame is then cleaned (NaN -> 0) and clipped to ``+-clip`` of the
  section. The gait clock, contact threshold and height-map grid are here too.
- ``control``: physics ``sim_dt``, ``decimation``, the control ``dt``, the joints in action order,
  the default pose ``q0``, the per-joint ``action_scale`` and ``clip_actions``: the PD target is
  ``q* = q0 + action_scale * clip(a, +-clip_actions)``.
- ``actuators``: per joint ``kp`` [Nm/rad], ``kd`` [Nm s/rad], ``armature`` [kg m^2] and
  ``torque_limit`` [Nm], read from the training env's compiled MuJoCo model. The deploy side sets
  these on its own model, as a real deployment sends them to its motor drivers.
- ``robot``: the MJCF (a path relative to the layout's folder: the export copies the robot and
  the assets it reads into ``robot/`` there, ``deploy.bundle``), base body, IMU site, standing
  keyframe and touch sensors.
- ``simulation``: nominal contact friction and the fall criteria (sim2sim and the report).
- ``training``: the task, the run and checkpoint, the resolved env config (the training-env side
  of ``deploy.sim2sim``) and ``command_ranges``, the command ranges the checkpoint trained on
  (``deploy.commands.CommandRange.from_training``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FORMAT = "tmp-rsl-policy"
VERSION = 1
REPO_ROOT = Path(__file__).resolve().parents[1]


class DeployError(Exception):
    """Bad input to the deploy side (layout file, policy file, command line): one clear message."""


# ----------------------------------------------------------------------------- the parsed layout
@dataclass(frozen=True)
class Component:
    """One named slice ``[start, end)`` of a frame: value = clip((raw - offset) * scale)."""

    name: str
    start: int
    end: int
    scale: np.ndarray
    """``(end - start,)``."""
    offset: np.ndarray
    """``(end - start,)``."""
    clip: float | None = None

    @property
    def size(self) -> int:
        return self.end - self.start

    def encode(self, raw: np.ndarray) -> np.ndarray:
        """``(size,)`` raw physical values -> observation entries ``(size,)``."""
        x = (np.asarray(raw, dtype=np.float64) - self.offset) * self.scale
        return x if self.clip is None else np.clip(x, -self.clip, self.clip)


@dataclass(frozen=True)
class FrameLayout:
    """One observation frame: ``size`` entries, its components by name (in slice order)."""

    name: str
    size: int
    simulation_only: bool
    components: dict[str, Component]


@dataclass(frozen=True)
class InputGroup:
    """A history of ``frames`` frames of layout ``frame`` (oldest first) inside the policy input."""

    group: str
    frame: str
    frames: int


@dataclass(frozen=True)
class Actuator:
    joint: str
    kp: float
    kd: float
    armature: float
    torque_limit: float


@dataclass(frozen=True)
class PolicySpec:
    """A parsed, checked ``policy.json`` (see the module docstring)."""

    path: Path
    onnx_file: str
    input_name: str
    output_name: str
    input_size: int
    num_actions: int
    inputs: list[InputGroup]
    frames: dict[str, FrameLayout]
    clip: float
    cycle_time: float
    ds_fraction: float
    still_command: float
    """The clock stops at phase 0 while the command's planar norm and |yaw rate| are both at most
    this (0: it always runs; files without the key: 0)."""
    contact_threshold: float
    height_map_x: tuple[float, float, int]
    height_map_y: tuple[float, float, int]
    sim_dt: float
    decimation: int
    joints: tuple[str, ...]
    default_joint_pos: np.ndarray
    """``(num_actions,)`` [rad]."""
    action_scale: np.ndarray
    """``(num_actions,)`` [rad per action unit]."""
    clip_actions: float
    actuators: list[Actuator]
    mjcf: str
    base_body: str
    imu_site: str
    keyframe: str
    foot_touch: tuple[str, ...]
    base_touch: tuple[str, ...]
    friction: float
    min_base_height: float
    max_tilt: float
    base_contact_force: float
    training: dict = field(default_factory=dict)

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.sim_dt * self.decimation

    @property
    def simulation_only(self) -> bool:
        """True when the input needs a frame no robot measures (a teacher's privileged frame)."""
        return any(self.frames[g.frame].simulation_only for g in self.inputs)

    def describe_inputs(self) -> str:
        """``"policy 15 x 47 + privileged 3 x 213"``."""
        return " + ".join(f"{g.group} {g.frames} x {self.frames[g.frame].size}" for g in self.inputs)

    def mjcf_path(self) -> Path:
        """The robot MJCF: absolute, else relative to the layout file's folder, else to the repository."""
        p = Path(self.mjcf)
        if p.is_absolute():
            return p
        for base in (self.path.parent, REPO_ROOT):
            if (base / p).is_file():
                return base / p
        return REPO_ROOT / p


# ----------------------------------------------------------------------------- reading
def _need(d: dict, key: str, where: str, kind: type | tuple[type, ...]):
    if not isinstance(d, dict) or key not in d:
        raise DeployError(f"{where}: missing {key!r}")
    v = d[key]
    if kind is float and isinstance(v, int) and not isinstance(v, bool):
        return float(v)
    if not isinstance(v, kind) or (isinstance(v, bool) and kind is not bool):
        raise DeployError(f"{where}: {key!r} must be {getattr(kind, '__name__', kind)}, got {v!r}")
    return v


def _vector(value, size: int, where: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise DeployError(f"{where}: expected a number or {size} numbers, got {value!r}") from e
    if arr.ndim == 0:
        return np.full(size, float(arr))
    if arr.shape != (size,):
        raise DeployError(f"{where}: expected a number or {size} numbers, got an array of shape {arr.shape}")
    return arr


def _frame(name: str, d: dict, where: str) -> FrameLayout:
    size = _need(d, "size", where, int)
    if size < 1:
        raise DeployError(f"{where}: size must be >= 1, got {size}")
    comps: dict[str, Component] = {}
    covered = np.zeros(size, dtype=int)
    for i, c in enumerate(_need(d, "components", where, list)):
        w = f"{where} component {i}"
        cname = _need(c, "name", w, str)
        start, end = _need(c, "start", w, int), _need(c, "end", w, int)
        if not 0 <= start < end <= size:
            raise DeployError(f"{where}: component {cname!r} [{start}, {end}) lies outside the frame of {size}")
        clip = c.get("clip")
        comps[cname] = Component(
            cname,
            start,
            end,
            _vector(c.get("scale", 1.0), end - start, f"{where} {cname}.scale"),
            _vector(c.get("offset", 0.0), end - start, f"{where} {cname}.offset"),
            None if clip is None else float(clip),
        )
        covered[start:end] += 1
    if (covered != 1).any():
        raise DeployError(f"{where}: the components do not cover the {size} entries exactly once")
    return FrameLayout(name, size, bool(d.get("simulation_only", False)), comps)


def _grid(value, where: str) -> tuple[float, float, int]:
    ok = isinstance(value, list) and len(value) == 3 and all(isinstance(v, (int, float)) for v in value)
    if not ok or isinstance(value[2], float) and not float(value[2]).is_integer():
        raise DeployError(f"{where}: expected [low, high, count], got {value!r}")
    return float(value[0]), float(value[1]), int(value[2])


def load_spec(path: str | Path) -> PolicySpec:
    """Read and check ``policy.json``; any problem raises one ``DeployError`` naming the field."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError) as e:  # unreadable, or not JSON
        raise DeployError(f"{path} cannot be read as JSON: {e}") from e
    w = path.name
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise DeployError(f"{w}: not a {FORMAT} layout file (written by play.py --export)")
    if d.get("version") != VERSION:
        raise DeployError(f"{w}: layout version {d.get('version')!r}, this code reads version {VERSION}")
    pol = _need(d, "policy", w, dict)
    obs = _need(d, "observations", w, dict)
    ctl = _need(d, "control", w, dict)
    rob = _need(d, "robot", w, dict)
    sim = _need(d, "simulation", w, dict)
    frames = {k: _frame(k, v, f"{w} observations.frames.{k}") for k, v in _need(obs, "frames", w, dict).items()}
    inputs = []
    for i, g in enumerate(_need(pol, "inputs", f"{w} policy", list)):
        gw = f"{w} policy.inputs[{i}]"
        frame = _need(g, "frame", gw, str)
        if frame not in frames:
            raise DeployError(f"{gw}: frame {frame!r} is not among observations.frames ({', '.join(frames)})")
        if g.get("order", "oldest_first") != "oldest_first":
            raise DeployError(f"{gw}: history order {g.get('order')!r}; this code reads oldest_first")
        inputs.append(InputGroup(_need(g, "group", gw, str), frame, _need(g, "frames", gw, int)))
    joints = tuple(_need(ctl, "joints", f"{w} control", list))
    n = len(joints)
    num_actions = _need(pol, "num_actions", f"{w} policy", int)
    if num_actions != n:
        raise DeployError(f"{w}: policy.num_actions is {num_actions} but control.joints names {n} joints")
    acts = []
    for i, a in enumerate(_need(d, "actuators", w, list)):
        aw = f"{w} actuators[{i}]"
        acts.append(
            Actuator(
                _need(a, "joint", aw, str),
                _need(a, "kp", aw, float),
                _need(a, "kd", aw, float),
                _need(a, "armature", aw, float),
                _need(a, "torque_limit", aw, float),
            )
        )
    if tuple(a.joint for a in acts) != joints:
        raise DeployError(f"{w}: the actuator table's joints are not control.joints in the same order")
    hm = obs.get("height_map", {})
    if not isinstance(hm, dict):
        raise DeployError(f"{w} observations: 'height_map' must be an object, got {hm!r}")
    spec = PolicySpec(
        path=path,
        onnx_file=_need(pol, "file", f"{w} policy", str),
        input_name=pol.get("input_name", "obs"),
        output_name=pol.get("output_name", "actions"),
        input_size=_need(pol, "input_size", f"{w} policy", int),
        num_actions=num_actions,
        inputs=inputs,
        frames=frames,
        clip=_need(obs, "clip", f"{w} observations", float),
        cycle_time=_need(_need(obs, "gait", w, dict), "cycle_time", f"{w} observations.gait", float),
        ds_fraction=_need(obs["gait"], "ds_fraction", f"{w} observations.gait", float),
        still_command=_need(obs["gait"], "still_command", f"{w} observations.gait", float)
        if "still_command" in obs["gait"]
        else 0.0,
        contact_threshold=_need(obs, "contact_threshold", f"{w} observations", float),
        height_map_x=_grid(hm.get("x", [0.0, 0.0, 1]), f"{w} observations.height_map.x"),
        height_map_y=_grid(hm.get("y", [0.0, 0.0, 1]), f"{w} observations.height_map.y"),
        sim_dt=_need(ctl, "sim_dt", f"{w} control", float),
        decimation=_need(ctl, "decimation", f"{w} control", int),
        joints=joints,
        default_joint_pos=_vector(_need(ctl, "default_joint_pos", f"{w} control", list), n, f"{w} control.q0"),
        action_scale=_vector(_need(ctl, "action_scale", f"{w} control", (list, float, int)), n, f"{w} control"),
        clip_actions=_need(ctl, "clip_actions", f"{w} control", float),
        actuators=acts,
        mjcf=_need(rob, "mjcf", f"{w} robot", str),
        base_body=_need(rob, "base_body", f"{w} robot", str),
        imu_site=_need(rob, "imu_site", f"{w} robot", str),
        keyframe=_need(rob, "keyframe", f"{w} robot", str),
        foot_touch=tuple(_need(rob, "foot_touch_sensors", f"{w} robot", list)),
        base_touch=tuple(_need(rob, "base_touch_sensors", f"{w} robot", list)),
        friction=_need(sim, "friction", f"{w} simulation", float),
        min_base_height=_need(sim, "min_base_height", f"{w} simulation", float),
        max_tilt=_need(sim, "max_tilt", f"{w} simulation", float),
        base_contact_force=_need(sim, "base_contact_force", f"{w} simulation", float),
        training=d.get("training", {}),
    )
    positive = {
        "control.sim_dt": spec.sim_dt,
        "control.decimation": spec.decimation,
        "gait.cycle_time": spec.cycle_time,
    }
    positive.update({f"policy.inputs[{i}].frames": g.frames for i, g in enumerate(inputs)})
    positive.update({f"actuators[{i}].torque_limit": a.torque_limit for i, a in enumerate(acts)})
    for key, value in positive.items():
        if not value > 0:
            raise DeployError(f"{w}: {key} must be > 0, got {value}")
    if not spec.still_command >= 0:
        raise DeployError(f"{w}: gait.still_command must be >= 0, got {spec.still_command}")
    for i, a in enumerate(acts):
        if min(a.kp, a.kd, a.armature) < 0:
            raise DeployError(f"{w}: actuators[{i}] ({a.joint}) has a negative kp, kd or armature")
    laid_out = sum(g.frames * frames[g.frame].size for g in inputs)
    if laid_out != spec.input_size:
        raise DeployError(
            f"{w}: policy.input_size is {spec.input_size} but the inputs lay out {laid_out} ({spec.describe_inputs()})"
        )
    if "height_map" in frames.get("privileged", FrameLayout("", 0, True, {})).components:
        cells = spec.height_map_x[2] * spec.height_map_y[2]
        if frames["privileged"].components["height_map"].size != cells:
            raise DeployError(f"{w}: the height map component does not hold the grid's {cells} points")
    return spec


# ----------------------------------------------------------------------------- writing (training side)
GROUP_FRAMES = {"policy": ("proprio", "proprio_frames"), "privileged": ("privileged", "privileged_frames")}
"""Env observation group -> (frame layout, ``ObservationsCfg`` field holding its history length)."""


def _frame_size(layout: dict[str, tuple[int, int]]) -> int:
    return max(b for _, b in layout.values())


def _components(layout: dict[str, tuple[int, int]], encoding: dict[str, dict], frame: str) -> list[dict]:
    missing = [k for k in layout if k not in encoding]
    if missing:
        raise ValueError(f"the {frame} frame has components without a deploy encoding: {', '.join(missing)}")
    return [{"name": k, "start": a, "end": b, **encoding[k]} for k, (a, b) in layout.items()]


def layout_from_env(env, input_groups: list[str], input_size: int, training: dict | None = None) -> dict:
    """The ``policy.json`` content of a policy whose input is ``input_groups`` of ``env`` concatenated
    (the leading ``input_size`` entries of them: an ROA student deploys its proprio history only).

    ``env`` is a ``CasbotLocomotionEnv``; the actuator table is read from its compiled model
    ``env.sim.mjm``, the frame layouts from ``env.layout``, the scales from ``env.cfg.observations``,
    the robot's parts and nominal mass from ``env.cfg.robot``. Raises ``ValueError`` for an input
    the deploy side cannot build (a group or component without a frame layout here).
    """
    import dataclasses

    import torch

    from cfg.overrides import jsonable

    cfg = env.cfg
    o, c, robot = cfg.observations, cfg.control, cfg.robot
    lay = env.layout
    sizes = {"proprio": _frame_size(lay.proprio), "privileged": _frame_size(lay.privileged)}
    inputs, at = [], 0
    for g in input_groups:
        if at >= input_size:
            break
        if g not in GROUP_FRAMES:
            raise ValueError(f"the policy reads observation group {g!r}, which has no deploy frame layout")
        frame, frames_field = GROUP_FRAMES[g]
        frames = int(getattr(o, frames_field))
        inputs.append({"group": g, "frame": frame, "frames": frames, "order": "oldest_first"})
        at += frames * sizes[frame]
    if at != input_size:
        raise ValueError(f"the policy input of {input_size} entries is not whole frames of {input_groups}")

    q0 = env.default_dof_pos.detach().cpu().double().tolist()
    proprio = _components(
        lay.proprio,
        {
            "clock": {"source": "(sin, cos) of 2 pi x gait phase"},
            "command": {"source": "velocity command vx, vy [m/s], yaw rate [rad/s]", "scale": list(o.command_scale)},
            "last_actions": {"source": "the action sent last step, clipped [action units]"},
            "dof_pos": {"source": "joint encoders [rad]", "scale": o.dof_pos_scale, "offset": q0},
            "dof_vel": {"source": "joint encoder velocities [rad/s]", "scale": o.dof_vel_scale},
            "base_ang_vel": {"source": "IMU gyro, base frame [rad/s]", "scale": o.ang_vel_scale},
            "euler": {"source": "roll, pitch, yaw of the IMU quaternion [rad]"},
        },
        "proprio",
    )
    privileged = _components(
        lay.privileged,
        {
            "action_diff": {"source": "action minus the action before it"},
            "base_lin_vel": {"source": "base linear velocity, base frame [m/s]", "scale": o.lin_vel_scale},
            "friction": {"source": "contact friction coefficient"},
            "contact_phase": {"source": "foot touch force above contact_threshold (0 right after a reset)"},
            "disturbance_force": {"source": "push force on the base, world x, y [N]", "scale": o.force_scale},
            "disturbance_torque": {"source": "push torque on the base, world frame [Nm]", "scale": o.torque_scale},
            "gait_phase": {"source": "stance mask of the gait clock (left, right)"},
            "body_weight": {"source": "total mass [kg]", "scale": 1.0 / robot.nominal_mass},
            "height_map": {
                "source": "base height above the terrain at the grid points (yaw-aligned, x-major) [m]",
                "offset": env.height_map_offset,
                "clip": 1.0,
            },
        },
        "privileged",
    )

    m = env.sim.mjm
    joints = list(env.dof_names)
    act_ids = [int(np.flatnonzero(m.actuator_trnid[:, 0] == m.joint(j).id)[0]) for j in joints]
    dof_ids = env.leg_dof_ids.detach().cpu().numpy()
    n = env.num_actions
    scale = getattr(env, "action_scale", c.action_scale)
    action_scale = torch.as_tensor(scale, dtype=torch.float64).detach().cpu().expand(n).tolist()
    actuators = [
        {
            "joint": j,
            "kp": float(m.actuator_gainprm[a, 0]),
            "kd": float(-m.actuator_biasprm[a, 2]),
            "armature": float(m.dof_armature[dof_ids[i]]),
            "torque_limit": float(m.actuator_forcerange[a, 1]),
        }
        for i, (j, a) in enumerate(zip(joints, act_ids, strict=True))
    ]
    mjcf = robot.mjcf_path.resolve()
    mjcf_str = mjcf.relative_to(REPO_ROOT).as_posix() if mjcf.is_relative_to(REPO_ROOT) else str(mjcf)
    t = cfg.termination
    out = {
        "format": FORMAT,
        "version": VERSION,
        "policy": {
            "file": "policy.onnx",
            "input_name": "obs",
            "output_name": "actions",
            "input_size": int(input_size),
            "num_actions": n,
            "inputs": inputs,
        },
        "observations": {
            "frames": {
                "proprio": {"size": sizes["proprio"], "components": proprio},
                "privileged": {
                    "size": sizes["privileged"],
                    "simulation_only": True,
                    "components": privileged,
                },
            },
            "clip": float(o.clip),
            "gait": {
                "cycle_time": float(cfg.gait.cycle_time),
                "ds_fraction": float(cfg.gait.ds_fraction),
                "still_command": float(cfg.gait.still_command),
                "phase": "(control steps since reset x dt / cycle_time) mod 1; 0 at the first observation, "
                "and 0 while the command's planar norm and |yaw rate| are both <= still_command (when > 0)",
            },
            "contact_threshold": float(c.contact_threshold),
            "height_map": {"x": list(o.height_map_x), "y": list(o.height_map_y), "order": "x_major"},
        },
        "control": {
            "dt": float(env.dt),
            "sim_dt": float(cfg.sim.dt),
            "decimation": int(cfg.sim.decimation),
            "joints": joints,
            "default_joint_pos": q0,
            "action_scale": action_scale,
            "clip_actions": float(c.clip_actions),
            "target": "q* = default_joint_pos + action_scale * clip(actions, +-clip_actions)",
        },
        "actuators": actuators,
        "robot": {
            "mjcf": mjcf_str,
            "base_body": robot.base_body,
            "imu_site": robot.imu_site,
            "keyframe": robot.keyframe,
            "foot_touch_sensors": list(robot.foot_touch),
            "base_touch_sensors": list(robot.termination_touch),
        },
        "simulation": {
            "friction": float(cfg.static_friction),
            "min_base_height": float(t.min_base_height),
            "max_tilt": float(t.max_tilt),
            "base_contact_force": float(t.base_contact_force),
        },
        "training": {**(training or {}), "env": jsonable(dataclasses.asdict(cfg))},
    }
    return out


def write_spec(path: str | Path, layout: dict) -> Path:
    """Write a :func:`layout_from_env` dict as ``policy.json`` (indented JSON); returns the path."""
    path = Path(path)
    path.write_text(json.dumps(layout, indent=2) + "\n")
    return path
