"""Sim2sim: an exported policy walking in native MuJoCo, beside the same rollout in the training env.

    python play.py --load_run RUN --export                      # policy.onnx + policy.json in the run
    python -m deploy.sim2sim RUN --command 0.5 0 0              # 10 s at a held 0.5 m/s
    python -m deploy.sim2sim RUN --commands "0 0.5 0 0; 5 0 0 0.5; 10 0 0 0" --seconds 15
    python -m deploy.sim2sim RUN --terrain stairs --step_height 0.05 --no_compare
    python -m deploy.sim2sim RUN --push_interval_s 4 --push_vel 0.4 --video walk.mp4
    python -m deploy.sim2sim RUN --command 0.5 0 0 --headings 8 --no_compare   # 8 start headings

``RUN`` is a folder with ``policy.onnx`` and ``policy.json`` (``play.py --export`` writes both into
the run, or into ``--export_dir``), or the path of the ``policy.onnx``. The native side loads the
robot MJCF into MuJoCo's C library, sets the actuator table of ``policy.json`` on it and runs the
policy at the layout's physics step and control decimation, its input built from the joint
encoders and the IMU (``deploy.observations``). A teacher's privileged frame is read from the
simulator (simulation only). A robot that falls is counted and respawned at the start.

Printed per command segment: mean forward and lateral speed and yaw rate (base frame, from
``--warmup_s`` after the segment starts); over the run: falls, the 90th percentile of the foot
contact forces over body weight, the share of torques at their limit, the action rate. On flat
ground the same rollout runs in the training env (nominal robot, MuJoCo-Warp on the CPU) and
the gap is printed beside it (``--no_compare`` skips it). ``--json`` writes both reports.

A command outside the range the policy was trained on (``policy.json`` ``training.env.commands``)
prints a ``warning:`` line. ``--headings K`` runs the native side again from K start headings
(yaw ``2 pi k / K``) and prints the speeds of each and their spread: the policy observes its
absolute world yaw, so its walk may depend on the way it faces.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from deploy.commands import CommandRange, CommandSchedule, PushSchedule, range_warnings
from deploy.observations import PolicyInput, SimPrivilegedFrame
from deploy.policy import OnnxPolicy, load_policy
from deploy.render import headless_gl, write_video
from deploy.report import RolloutRecorder, format_report
from deploy.spec import DeployError, PolicySpec


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="python -m deploy.sim2sim", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("policy", metavar="RUN_OR_POLICY_DIR", help="folder with policy.onnx + policy.json, or a .onnx")
    cmd = p.add_mutually_exclusive_group()
    cmd.add_argument(
        "--command", type=float, nargs=3, metavar=("VX", "VY", "YAW"), help="held command (default 0.5 0 0)"
    )
    cmd.add_argument("--commands", metavar="SCHEDULE", help="'T VX VY YAW; ...' or a file of such lines")
    p.add_argument("--seconds", type=float, default=None, help="run length [s] (default 10, or the schedule's + 5)")
    p.add_argument("--warmup_s", type=float, default=1.0, help="skip this long after each command change [s]")
    p.add_argument("--terrain", choices=("flat", "slope", "stairs"), default="flat")
    p.add_argument("--slope_deg", type=float, default=8.0)
    p.add_argument("--step_height", type=float, default=0.06)
    p.add_argument("--friction", type=float, default=None, help="contact friction (default: the layout's nominal)")
    p.add_argument("--push_interval_s", type=float, default=None, help="push the base every this many seconds")
    p.add_argument("--push_vel", type=float, default=0.4, help="push: velocity change up to this per axis [m/s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--mjcf", default=None, help="robot MJCF (default: the one policy.json names)")
    p.add_argument("--no_compare", action="store_true", help="skip the training-env rollout")
    p.add_argument(
        "--headings",
        type=int,
        default=None,
        metavar="K",
        help="also run the native side from K evenly spaced start headings and report the spread of the speeds",
    )
    p.add_argument("--json", default=None, metavar="PATH", help="write the reports as JSON")
    p.add_argument("--video", default=None, metavar="PATH.mp4", help="render the native run offscreen")
    p.add_argument("--viewer", action="store_true", help="watch the native run in mujoco.viewer (needs a display)")
    return p.parse_args(argv)


def run_native(
    spec: PolicySpec,
    policy: OnnxPolicy,
    robot,
    schedule: CommandSchedule,
    pushes: PushSchedule | None = None,
    warmup_s: float = 1.0,
    on_step=None,
    yaw: float = 0.0,
) -> dict:
    """``deploy.report`` dict of ``policy`` driving ``robot`` (a ``deploy.scene.SimRobot``) under
    ``schedule``, starting (and restarting after a fall) facing ``yaw`` [rad]; pushes are drawn
    relative to that heading. ``on_step()`` runs after every control step (rendering, the viewer)
    and may return False to stop."""
    sim_only = SimPrivilegedFrame(spec, robot) if spec.simulation_only else None
    inputs = PolicyInput(spec, sim_only)
    rec = RolloutRecorder(robot.torque_limit, spec.contact_threshold, warmup_s)
    q0, scale, clip = spec.default_joint_pos, spec.action_scale, spec.clip_actions
    robot.reset(yaw=yaw)
    wrench = np.zeros(6)
    for k in range(int(round(schedule.seconds / spec.dt))):
        t = k * spec.dt
        cmd = schedule(t)
        obs = inputs.observe(robot.read_sensors(), cmd, wrench)
        act = np.clip(policy(obs), -clip, clip)
        wrench = pushes.wrench(t, robot.mass, yaw) if pushes is not None else np.zeros(6)
        robot.step(q0 + scale * act, wrench)
        last = inputs.action
        inputs.sent(act)
        v, w = robot.base_velocity()
        fell = robot.fallen()
        rec.add(
            t,
            cmd,
            v[None],
            w[None],
            robot.foot_forces()[None],
            robot.torques()[None],
            act[None],
            last[None],
            [robot.weight],
            [fell],
            [not fell],
        )
        if fell:
            robot.reset(yaw=yaw)
            inputs.reset()
            wrench = np.zeros(6)
        if on_step is not None and on_step() is False:
            schedule = CommandSchedule([(s.start, s.command) for s in schedule.segments if s.start <= t], t + spec.dt)
            break
    return rec.report(schedule)


def run_headings(
    spec: PolicySpec,
    policy: OnnxPolicy,
    robot,
    schedule: CommandSchedule,
    headings: int,
    pushes: PushSchedule | None = None,
    warmup_s: float = 1.0,
) -> dict:
    """The native run from ``headings`` evenly spaced start yaws ``2 pi k / headings``: per heading
    its yaw and the first segment's speeds and the falls, and over the headings the min, max,
    spread (max - min) and standard deviation of the forward speed and of the yaw rate."""
    rows = []
    for k in range(headings):
        yaw = 2.0 * np.pi * k / headings
        r = run_native(spec, policy, robot, schedule, pushes, warmup_s, yaw=yaw)
        keys = ("forward_speed", "lateral_speed", "yaw_rate", "falls")
        rows.append({"yaw": yaw, **{key: r[key] for key in keys}})
    out: dict = {"command": list(schedule.segments[0].command), "headings": rows}
    for key in ("forward_speed", "yaw_rate"):
        v = np.array([r[key] for r in rows])
        out[key] = {
            "min": float(v.min()),
            "max": float(v.max()),
            "spread": float(v.max() - v.min()),
            "std": float(v.std()),
        }
    out["falls"] = int(sum(r["falls"] for r in rows))
    return out


def format_headings(h: dict) -> str:
    """``run_headings``'s result as lines: one per heading, then the spread."""
    c = h["command"]
    lines = [f"start headings (native MuJoCo, command {c[0]:+.2f} {c[1]:+.2f} {c[2]:+.2f}, first segment)"]
    lines.append(
        f"  {'yaw [deg]':>10s}{'forward [m/s]':>15s}{'lateral [m/s]':>15s}{'yaw rate [rad/s]':>18s}{'falls':>7s}"
    )
    for r in h["headings"]:
        lines.append(
            f"  {np.degrees(r['yaw']):10.1f}{r['forward_speed']:+15.3f}{r['lateral_speed']:+15.3f}"
            f"{r['yaw_rate']:+18.3f}{r['falls']:7d}"
        )
    f, w = h["forward_speed"], h["yaw_rate"]
    lines.append(
        f"  forward speed {f['min']:+.3f} to {f['max']:+.3f} m/s (spread {f['spread']:.3f}, std {f['std']:.3f}); "
        f"yaw rate {w['min']:+.3f} to {w['max']:+.3f} rad/s (spread {w['spread']:.3f}); falls {h['falls']}"
    )
    return "\n".join(lines)


def _schedule(a: argparse.Namespace) -> CommandSchedule:
    if a.seconds is not None and not a.seconds > 0:
        raise DeployError(f"--seconds must be > 0, got {a.seconds}")
    if a.commands:
        return CommandSchedule.parse(a.commands, a.seconds)
    return CommandSchedule.held(tuple(a.command) if a.command else (0.5, 0.0, 0.0), a.seconds or 10.0)


def _viewer(model, data, dt: float):
    """A passive ``mujoco.viewer`` and its per-step callback (real time), or a ``DeployError``."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise DeployError("--viewer needs a display (DISPLAY is not set); use --video PATH.mp4 instead")
    if os.environ.get("MUJOCO_GL") in ("egl", "osmesa"):
        raise DeployError(f"--viewer needs an on-screen GL context, but MUJOCO_GL={os.environ['MUJOCO_GL']}")
    import mujoco.viewer

    try:
        viewer = mujoco.viewer.launch_passive(model, data)
    except Exception as e:  # GLFW and platform errors (macOS needs mjpython)
        raise DeployError(f"--viewer cannot open a window: {e}") from e
    clock = [time.perf_counter()]

    def step() -> bool:
        viewer.sync()
        clock[0] += dt
        time.sleep(max(0.0, clock[0] - time.perf_counter()))
        return viewer.is_running()

    return viewer, step


def _renderer(model, data, frames: list):
    """An offscreen renderer following the base, appending one frame per call to ``frames``."""
    import mujoco

    try:
        renderer = mujoco.Renderer(model, 480, 640)
    except Exception as e:  # no GL context
        raise DeployError(f"--video cannot render offscreen (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {e}") from e
    cam = mujoco.MjvCamera()
    cam.distance, cam.elevation, cam.azimuth = 3.5, -20.0, 135.0

    def step() -> bool:
        cam.lookat[:] = data.qpos[:3]
        renderer.update_scene(data, camera=cam)
        frames.append(renderer.render())
        return True

    return step


def main(argv=None) -> int:
    a = parse_args(argv)
    if a.video and not a.viewer and "mujoco" not in sys.modules and headless_gl() is None:
        print("error: --video needs EGL or OSMesa for headless rendering (neither found)", file=sys.stderr)
        return 2
    viewer = None
    try:
        spec, policy = load_policy(a.policy)
        schedule = _schedule(a)
        pushes = PushSchedule(a.push_interval_s, a.push_vel, schedule.seconds, a.seed) if a.push_interval_s else None
        if a.warmup_s < 0:
            raise DeployError(f"--warmup_s must be >= 0, got {a.warmup_s}")
        if a.headings is not None and a.headings < 1:
            raise DeployError(f"--headings must be >= 1, got {a.headings}")
        for line in range_warnings(schedule, CommandRange.from_training(spec.training)):
            print(line, file=sys.stderr)

        from deploy.scene import SceneCfg, SimRobot, build_model

        scene = SceneCfg(terrain=a.terrain, slope_deg=a.slope_deg, step_height=a.step_height, friction=a.friction)
        robot = SimRobot(build_model(spec, scene, a.mjcf), spec)
        hooks, frames = [], []
        if a.viewer:
            viewer, hook = _viewer(robot.model, robot.data, spec.dt)
            hooks.append(hook)
        if a.video:
            hooks.append(_renderer(robot.model, robot.data, frames))
        on_step = (lambda: all([h() for h in hooks])) if hooks else None
        kind = "teacher: privileged frame from the simulator" if spec.simulation_only else "proprioceptive"
        print(f"policy: {spec.path.parent} ({spec.describe_inputs()}, {kind})")
        print(f"native MuJoCo: {a.terrain}, {schedule.seconds:g} s at {1 / spec.dt:g} Hz, physics {spec.sim_dt:g} s")
        start = time.perf_counter()
        native = run_native(spec, policy, robot, schedule, pushes, a.warmup_s, on_step)
        print(f"  {time.perf_counter() - start:.1f} s wall")
        training = None
        if not a.no_compare and a.terrain == "flat":
            from deploy.train_env import training_env_rollout

            print("training env (MuJoCo-Warp, CPU, nominal robot): same commands")
            start = time.perf_counter()
            training = training_env_rollout(spec, policy, schedule, pushes, a.warmup_s, a.seed)
            print(f"  {time.perf_counter() - start:.1f} s wall")
        elif not a.no_compare:
            print("training env: compared on flat ground only (its terrain is the curriculum grid)")
        headings = None
        if a.headings:
            start = time.perf_counter()
            headings = run_headings(spec, policy, robot, schedule, a.headings, pushes, a.warmup_s)
            print(f"  {a.headings} start headings: {time.perf_counter() - start:.1f} s wall")
    except DeployError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    finally:
        if viewer is not None:
            viewer.close()
    print(format_report(native, training))
    if headings is not None:
        print(format_headings(headings))
    if a.video and frames:
        write_video(a.video, frames, fps=int(round(1.0 / spec.dt)))
        print(f"video: {a.video} ({len(frames)} frames)")
    if a.json:
        out = {"policy": str(spec.path.parent), "terrain": a.terrain, "native": native, "training_env": training}
        if headings is not None:
            out["headings"] = headings
        Path(a.json).write_text(json.dumps(out, indent=2) + "\n")
        print(f"report: {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
