"""Roll out a trained run: per-episode tracking error and falls, optional video, TorchScript/ONNX export.

    python play.py --task casbot_teacher --load_run RUN [--checkpoint model_100.pt]
    python play.py --task casbot_student --load_run RUN --terrain stairs --level 5 --command 1.0 0 0
    python play.py --task casbot_student --load_run RUN --video out.mp4   # MUJOCO_GL=egl on GPU machines
    python play.py --load_run RUN --export        # policy.pt, policy.onnx, policy.json in the run (deploy/)
    python play.py --task casbot_teacher --load_run RUN --set env.randomization.push_robots=false

``--load_run`` is a run name under ``logs/<task>/``, a run folder, or a checkpoint file. The env is
the one the run was last trained in, built from its ``config.json`` (``cfg.records``), not from the
task's current defaults; ``--set env.KEY=VALUE`` changes it on top for this rollout (pushes off,
noise off, another friction...). Export writes
the deployable actor (observation normaliser + MLP, deterministic) and prints the max abs difference
of both files' actions against the in-memory policy on random inputs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from deploy.render import headless_gl, write_video

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

TERRAIN_CHOICES = ("any", "rough", "discrete", "slope_up", "slope_down", "stairs_up", "stairs_down")


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default=None, help="default: the task the run's config.json names")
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
    p.add_argument("--export", action="store_true", help="write policy.pt, policy.onnx and policy.json (deploy/)")
    p.add_argument("--export_dir", default=None, help="with --export: write there instead of into the run folder")
    p.add_argument("--teacher", default=None, help="student runs: teacher run/checkpoint if not where training saw it")
    p.add_argument("--log_root", default=str(ROOT / "logs"))
    return p.parse_args(argv)


class PlayError(Exception):
    pass


def load_run(args, env_overrides=None):
    """Env + policy of a run. Returns ``(env, runner, ckpt_path, run_dir)``.

    The env config is the run's recorded one (``config.json`` ``env``; fields it lacks take the
    task's defaults, with a warning). ``args`` needs ``task, load_run, checkpoint, log_root, device,
    num_envs, seed, command`` (and may carry ``set``: ``env.KEY=VALUE`` items applied on top);
    ``env_overrides(env_cfg)`` may edit the env config before the env is built (evaluation).
    """
    import torch

    from cfg import UnknownTaskError, get_task
    from cfg.overrides import OverrideError, apply_overrides
    from cfg.records import RecordError, env_from_record, read_record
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
    try:
        cfg = read_record(run_dir)
    except RecordError as e:
        raise PlayError(str(e)) from e
    if cfg.get("task", task.name) != task.name:
        raise PlayError(f"run {run_dir} was trained as {cfg.get('task')!r}, not {task.name!r}")
    try:
        device = pick_device(args.device)
    except CliError as e:
        raise PlayError(str(e)) from e
    try:  # the env the run trained in, as its config.json records it
        env_cfg = env_from_record(cfg["env"], task.env_cfg(), source=str(run_dir / "config.json"))
    except RecordError as e:
        raise PlayError(str(e)) from e
    extra = list(getattr(args, "set", None) or [])  # this rollout's --set, on top of the run's own
    bad = [o for o in extra if not o.strip().startswith("env.")]
    if bad:
        raise PlayError(f"--set {bad[0]}: a rollout changes env settings only (keys start with env.)")
    try:
        apply_overrides({"env": env_cfg}, extra)
    except OverrideError as e:
        raise PlayError(str(e)) from e
    env_cfg.num_envs = args.num_envs or (64 if device.startswith("cuda") else 4)
    env_cfg.seed = args.seed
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


def export_onnx(actor, path: Path) -> None:
    """The deployable actor as one ONNX file with a dynamic batch axis (``obs (B, D) -> actions (B, A)``)."""
    import torch

    model = actor.as_onnx(verbose=False).to("cpu").eval()
    (x,) = model.get_dummy_inputs()
    torch.onnx.export(
        model,
        (x.expand(2, -1).clone(),),  # a batch of 2: torch.export specialises a dimension traced at 1
        str(path),
        input_names=model.input_names,
        output_names=model.output_names,
        dynamic_shapes=({0: torch.export.Dim("batch")},),
        opset_version=18,
        external_data=False,
        verbose=False,
    )
    import onnx

    dim = onnx.load(str(path), load_external_data=False).graph.input[0].type.tensor_type.shape.dim[0]
    if not dim.dim_param:  # an op of the actor specialised the batch under torch.export
        raise PlayError(f"{path.name}: the exported graph has a fixed batch of {dim.dim_value}, not a dynamic one")


def export(runner, run_dir: Path, out_dir: Path | None = None, training: dict | None = None) -> dict:
    """TorchScript + ONNX of the deployable actor and its ``policy.json``; returns max abs diffs on
    random inputs.

    The exported files take the concatenation of the deployable observation groups (for ROA only
    the proprio history, its leading group) and are compared against the in-memory policy in eval
    mode on the same 64 random observations (onnxruntime where installed, else ONNX's reference
    evaluator). ``policy.json`` (``deploy.spec``) holds the observation layout, the control and the
    actuator table of ``runner.env``; ``training`` (task, run, checkpoint) goes into it too. It is
    left out for an input that no deployment builds (``policy_json`` in the result says why).
    Files go into ``out_dir`` (default ``run_dir``).
    """
    import torch
    from tensordict import TensorDict

    from deploy.spec import layout_from_env, write_spec

    out_dir = Path(out_dir or run_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    runner.export_policy_to_jit(str(out_dir), "policy.pt")
    actor = runner.alg.get_policy().to("cpu").eval()
    export_onnx(actor, out_dir / "policy.onnx")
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
        jit = torch.jit.load(str(out_dir / "policy.pt"))(x_in)
    out = {"torchscript_max_abs_diff": float((jit - ref).abs().max()), "input_dim": int(x_in.shape[1])}
    try:
        import onnxruntime as ort

        sess = ort.InferenceSession(str(out_dir / "policy.onnx"), providers=["CPUExecutionProvider"])
        onnx_out = sess.run(None, {"obs": x_in.numpy()})[0]
        out["onnx_checked_with"] = "onnxruntime"
    except ImportError:
        import onnx
        from onnx.reference import ReferenceEvaluator

        model = onnx.load(str(out_dir / "policy.onnx"))
        onnx_out = ReferenceEvaluator(model).run(None, {"obs": x_in.numpy()})[0]
        out["onnx_checked_with"] = "onnx.reference"
    out["onnx_max_abs_diff"] = float(abs(torch.as_tensor(onnx_out) - ref).max())
    runner.alg.get_policy().to(runner.device)
    try:
        layout = layout_from_env(runner.env, list(actor.obs_groups), deploy_dim, training)
    except ValueError as e:  # an input no deployment builds (the oracle's full state): no layout file
        out["policy_json"] = f"not written: {e}"
    else:
        write_spec(out_dir / "policy.json", layout)
        out["policy_json"] = "written"
    return out


def task_of_run(load_run: str) -> str:
    """The task named by the ``config.json`` of a run folder or checkpoint path (``--task`` not given)."""
    p = Path(load_run)
    record = (p if p.is_dir() else p.parent) / "config.json"
    try:
        task = json.loads(record.read_text()).get("task")
    except (OSError, ValueError, AttributeError):
        task = None
    if not isinstance(task, str):
        raise PlayError(f"--task is needed: {load_run} is not a run folder (or checkpoint) whose config.json names one")
    return task


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.video and "mujoco" not in sys.modules and headless_gl() is None:
        print("error: --video needs EGL or OSMesa for headless rendering (neither found)", file=sys.stderr)
        return 2
    try:
        if args.task is None:
            args.task = task_of_run(args.load_run)
        env, runner, ckpt, run_dir = load_run(args)
        if args.export:
            out_dir = Path(args.export_dir) if args.export_dir else run_dir
            training = {"task": args.task, "run": str(run_dir), "checkpoint": ckpt.name}
            diffs = export(runner, run_dir, out_dir, training)
            files = ("policy.pt", "policy.onnx") + (("policy.json",) if diffs["policy_json"] == "written" else ())
            print(f"exported {', '.join(str(out_dir / f) for f in files)}")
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


if __name__ == "__main__":
    sys.exit(main())
