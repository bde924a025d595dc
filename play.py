"""Roll out a trained run: per-episode tracking error and falls, optional video, TorchScript/ONNX export.

    python play.py --task casbot_teacher --load_run RUN [--checkpoint model_100.pt]
    python play.py --task casbot_student --load_run RUN --terrain stairs --level 5 --command 1.0 0 0
    python play.py --task casbot_student --load_run RUN --video out.mp4   # MUJOCO_GL=egl on GPU machines
    python play.py --task casbot_student --load_run RUN --export          # policy.pt + policy.onnx in the run
    python play.py --task casbot_teacher --load_run RUN --set env.randomization.push_robots=false

``--load_run`` is a run name under ``logs/<task>/``, a run folder, or a checkpoint file. The env is
the one the run was last trained in (its recorded ``--set``); ``--set env.KEY=VALUE`` changes it on
top for this rollout (pushes off, noise off, another friction...). Export writes
the deployable actor (observation normaliser + MLP, deterministic) and prints the max abs difference
of both files' actions against the in-memory policy on random inputs.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path


def headless_gl() -> str | None:
    """Pick MuJoCo's headless GL backend (EGL, else OSMesa) if none is set; must run before ``import mujoco``.

    Returns the backend, or None where neither library exists (rendering is then unavailable, but
    everything else works: mujoco fails at import if told to use a backend it cannot load).
    """
    import ctypes.util

    if "MUJOCO_GL" not in os.environ:
        for backend, lib in (("egl", "EGL"), ("osmesa", "OSMesa")):
            if ctypes.util.find_library(lib):
                os.environ["MUJOCO_GL"] = backend
                break
    return os.environ.get("MUJOCO_GL")


ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

TERRAIN_CHOICES = ("any", "rough", "discrete", "slope_up", "slope_down", "stairs_up", "stairs_down")


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", required=True)
    p.add_argument("--load_run", required=True)
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--num_envs", type=int, default=None)
    p.add_argument("--steps", type=int, default=None, help="control steps to roll out (default: one episode)")
    p.add_argument("--terrain", choices=TERRAIN_CHOICES, default="any")
    p.add_argument("--level", type=int, default=None, help="terrain level for every env (default: curriculum)")
    p.add_argument("--command", type=float, nargs=3, default=None, metavar=("VX", "VY", "YAW"))
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="env.KEY=VALUE",
        help="change an env setting for this rollout, after the run's own (repeatable)",
    )
    p.add_argument("--device", default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--video", default=None, help="write an mp4 of env 0 (MuJoCo offscreen renderer)")
    p.add_argument("--export", action="store_true")
    p.add_argument("--teacher", default=None, help="student runs: teacher run/checkpoint if not where training saw it")
    p.add_argument("--log_root", default=str(ROOT / "logs"))
    return p.parse_args(argv)


class PlayError(Exception):
    pass


def load_run(args, env_overrides=None):
    """Env + policy of a run. Returns ``(env, runner, ckpt_path, run_dir)``.

    ``args`` needs ``task, load_run, checkpoint, log_root, device, num_envs, seed, command`` (and may
    carry ``set``: ``env.KEY=VALUE`` items applied after the run's recorded ones);
    ``env_overrides(env_cfg)`` may edit the env config before the env is built (evaluation).
    """
    import torch

    from cfg import UnknownTaskError, get_task
    from cfg.overrides import OverrideError, apply_overrides, warn_env_changes
    from envs.locomotion_env import CasbotLocomotionEnv
    from tmp_rsl.runners import AtomicOnPolicyRunner, TMPRunner
    from tmp_rsl.teacher import TeacherError, load_teacher_spec, resolve_teacher
    from train import CliError, env_dims, pick_device

    try:
        task = get_task(args.task)
    except UnknownTaskError as e:
        raise PlayError(str(e)) from e
    try:
        run_dir, ckpt = resolve_teacher(args.load_run, Path(args.log_root) / task.name, args.checkpoint)
    except TeacherError as e:
        raise PlayError(str(e).replace("teacher ", "")) from e
    cfg = json.loads((run_dir / "config.json").read_text())
    if cfg.get("task", task.name) != task.name:
        raise PlayError(f"run {run_dir} was trained as {cfg.get('task')!r}, not {task.name!r}")
    try:
        device = pick_device(args.device)
    except CliError as e:
        raise PlayError(str(e)) from e
    env_cfg = task.env_cfg()
    trained = [o for o in cfg.get("overrides", []) if o.startswith("env.")]  # the run's train.py --set
    try:
        apply_overrides({"env": env_cfg}, trained)
    except OverrideError as e:
        raise PlayError(f"run {run_dir}: its recorded --set no longer applies: {e}") from e
    extra = list(getattr(args, "set", None) or [])  # this rollout's --set, on top of the run's own
    bad = [o for o in extra if not o.strip().startswith("env.")]
    if bad:
        raise PlayError(f"--set {bad[0]}: a rollout changes env settings only (keys start with env.)")
    try:
        apply_overrides({"env": env_cfg}, extra)
    except OverrideError as e:
        raise PlayError(str(e)) from e
    warn_env_changes(run_dir, cfg.get("env"), env_cfg, extra)  # the keys set here are no surprise
    env_cfg.num_envs = args.num_envs or (64 if device.startswith("cuda") else 4)
    env_cfg.seed = args.seed
    env_cfg.terrain.num_levels = cfg["env"]["terrain"]["num_levels"]
    env_cfg.terrain.curriculum = False
    env_cfg.commands.curriculum = False  # a rollout keeps the command ranges it starts with
    if getattr(args, "command", None) is not None:
        env_cfg.commands.resample_time_s = 1e9
    if env_overrides is not None:
        env_overrides(env_cfg)
    env = CasbotLocomotionEnv(env_cfg, device)
    agent = dict(cfg["agent"])
    runner_cls = AtomicOnPolicyRunner
    if task.needs_teacher:
        teacher_path = cfg.get("teacher")
        override = getattr(args, "teacher", None)
        try:
            if override:
                t_dir, t_ckpt = resolve_teacher(override, Path(args.log_root) / (task.teacher_task or ""))
            elif teacher_path and Path(teacher_path).is_file():
                t_dir, t_ckpt = Path(teacher_path).parent, Path(teacher_path)
            else:
                raise PlayError(
                    f"student run {run_dir} names teacher {teacher_path!r}, which is not on this machine"
                    " (pass --teacher RUN_OR_CHECKPOINT)"
                )
            agent["teacher"] = load_teacher_spec(t_dir, t_ckpt, env_dims(env), env.num_actions)
        except TeacherError as e:
            raise PlayError(str(e)) from e
        runner_cls = TMPRunner
    runner = runner_cls(env, agent, log_dir=None, device=device)
    try:
        runner.load(str(ckpt), map_location=device)
    except Exception as e:
        raise PlayError(f"checkpoint {ckpt} cannot be loaded: {type(e).__name__}: {e}") from e
    torch.manual_seed(args.seed)
    return env, runner, ckpt, run_dir


def place(env, args) -> None:
    import torch

    from envs.terrain import TerrainType

    cols = env.terrain_cols
    if args.terrain != "any":
        want = TerrainType[args.terrain.upper()]
        match = (env.tterrain.types == int(want)).nonzero().flatten()
        if match.numel() == 0:
            raise PlayError(f"terrain {args.terrain} has no column in this terrain grid")
        cols = match[torch.arange(env.num_envs, device=env.device) % match.numel()]
    levels = env.terrain_levels
    if args.level is not None:
        if not 0 <= args.level < env.cfg.terrain.num_levels:
            raise PlayError(f"--level must be in [0, {env.cfg.terrain.num_levels - 1}]")
        levels = torch.full_like(levels, args.level)
    env.place_envs(levels, cols)
    if args.command is not None:
        env.commands[:] = torch.tensor(args.command, device=env.device)


def rollout(env, policy, steps: int, frames_cb=None) -> dict:
    """Roll out ``steps`` control steps; per-episode mean tracking error ``||CMD_xy - v_xy||`` and falls."""
    import torch

    obs = env.get_observations()
    n = env.num_envs
    err_sum = torch.zeros(n, device=env.device)
    length = torch.zeros(n, device=env.device)
    episodes, errors, falls = 0, [], 0
    for _ in range(steps):
        with torch.inference_mode():
            actions = policy(obs)
        cmd = env.commands[:, :2].clone()
        obs, _, dones, extras = env.step(actions)
        v = env.base_lin_vel[:, :2]
        err_sum += torch.where(dones, torch.zeros_like(err_sum), torch.linalg.vector_norm(cmd - v, dim=1))
        length += (~dones).float()
        if frames_cb is not None:
            frames_cb()
        if dones.any():
            d = dones.nonzero().flatten()
            errors += (err_sum[d] / length[d].clamp(min=1)).tolist()
            falls += int((dones & ~extras["time_outs"]).sum())
            episodes += d.numel()
            err_sum[d] = 0
            length[d] = 0
    alive = length > 0
    errors += (err_sum[alive] / length[alive]).tolist()
    return {
        "episodes": episodes + int(alive.sum()),
        "falls": falls,
        "mean_tracking_error": sum(errors) / max(len(errors), 1),
        "per_episode_tracking_error": errors,
    }


def export(runner, run_dir: Path) -> dict:
    """TorchScript + ONNX of the deployable actor; returns max abs diffs on random inputs.

    The exported files take the concatenation of the deployable observation groups (for ROA only
    the proprio history, its leading group) and are compared against the in-memory policy in eval
    mode on the same random observations.
    """
    import torch
    from tensordict import TensorDict

    runner.export_policy_to_jit(str(run_dir), "policy.pt")
    runner.export_policy_to_onnx(str(run_dir), "policy.onnx")
    actor = runner.alg.get_policy().to("cpu").eval()
    obs = runner.env.get_observations().to("cpu")
    x = torch.randn(64, actor.obs_dim) * 2.0
    groups, start = {}, 0
    for g in actor.obs_groups:
        d = obs[g].shape[-1]
        groups[g] = x[:, start : start + d]
        start += d
    deploy_dim = getattr(actor.as_jit(), "input_size", actor.obs_dim)  # ROA: the proprio history only
    x_in = x[:, :deploy_dim]
    with torch.no_grad():
        ref = actor(TensorDict(groups, batch_size=[64]))
        jit = torch.jit.load(str(run_dir / "policy.pt"))(x_in)
    out = {"torchscript_max_abs_diff": float((jit - ref).abs().max()), "input_dim": int(x_in.shape[1])}
    try:
        import onnxruntime as ort

        sess = ort.InferenceSession(str(run_dir / "policy.onnx"))
        onnx_out = sess.run(None, {"obs": x_in.numpy()})[0]
    except ImportError:
        import onnx
        from onnx.reference import ReferenceEvaluator

        model = onnx.load(str(run_dir / "policy.onnx"))
        onnx_out = ReferenceEvaluator(model).run(None, {"obs": x_in.numpy()})[0]
    out["onnx_max_abs_diff"] = float(abs(torch.as_tensor(onnx_out) - ref).max())
    runner.alg.get_policy().to(runner.device)
    return out


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.video and "mujoco" not in sys.modules and headless_gl() is None:
        print("error: --video needs EGL or OSMesa for headless rendering (neither found)", file=sys.stderr)
        return 2
    try:
        env, runner, ckpt, run_dir = load_run(args)
        if args.export:
            diffs = export(runner, run_dir)
            print(f"exported {run_dir / 'policy.pt'} and {run_dir / 'policy.onnx'}")
            print(json.dumps(diffs))
            return 0
        place(env, args)
    except PlayError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    policy = runner.get_inference_policy(device=env.device)
    steps = args.steps or env.max_episode_length
    renderer, frames = None, []
    cb = None
    if args.video:
        import mujoco

        renderer = mujoco.Renderer(env.mjm, 480, 640)
        data = mujoco.MjData(env.mjm)
        cam = mujoco.MjvCamera()
        cam.distance, cam.elevation, cam.azimuth = 3.5, -20.0, 135.0

        def cb():
            data.qpos[:] = env.sim.qpos[0].cpu().numpy()
            mujoco.mj_forward(env.mjm, data)
            cam.lookat[:] = data.qpos[:3]
            renderer.update_scene(data, camera=cam)
            frames.append(renderer.render())

    stats = rollout(env, policy, steps, cb)
    print(f"checkpoint: {ckpt}")
    print(json.dumps({k: v for k, v in stats.items() if k != "per_episode_tracking_error"}))
    if args.video and frames:
        write_video(args.video, frames, fps=int(round(1.0 / env.dt)))
        print(f"video: {args.video} ({len(frames)} frames)")
    return 0


def write_video(path: str, frames, fps: int) -> None:
    """mp4 through imageio/ffmpeg if present, else a folder of PNG frames next to ``path``."""
    try:
        import imageio.v2 as imageio

        imageio.mimwrite(path, frames, fps=fps)
    except Exception:
        import numpy as np

        out = Path(path).with_suffix("")
        out.mkdir(parents=True, exist_ok=True)
        for i, f in enumerate(frames):
            np.save(out / f"frame_{i:05d}.npy", f)
        print(f"imageio/ffmpeg unavailable: raw frames in {out}")


if __name__ == "__main__":
    sys.exit(main())
