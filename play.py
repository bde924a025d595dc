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
of both files' actions against the in-memory policy on random inputs. The work is
``runs.loading`` (``load_run``, ``place``), ``runs.rollout`` and ``deploy.export``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from deploy.render import headless_gl, write_video
from runs import RunError
from runs.loading import TERRAIN_CHOICES, check_count, load_run, place, task_of_run
from runs.rollout import EnvVideo, rollout

ROOT = Path(__file__).resolve().parent


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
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


def export_run(args: argparse.Namespace, runner, ckpt: Path, run_dir: Path) -> None:
    """``--export``: the policy files into ``--export_dir`` (default: the run folder), their diffs printed."""
    from deploy.export import export

    out_dir = Path(args.export_dir) if args.export_dir else run_dir
    training = {"task": args.task, "run": str(run_dir), "checkpoint": ckpt.name}
    diffs = export(runner, run_dir, out_dir, training)
    files = ("policy.pt", "policy.onnx") + (("policy.json",) if diffs["policy_json"] == "written" else ())
    print(f"exported {', '.join(str(out_dir / f) for f in files)}")
    print(json.dumps(diffs))


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.video and "mujoco" not in sys.modules and headless_gl() is None:
        print("error: --video needs EGL or OSMesa for headless rendering (neither found)", file=sys.stderr)
        return 2
    from deploy.spec import DeployError  # after the GL backend is chosen (--video): before any mujoco import

    try:
        check_count("--steps", args.steps)
        check_count("--num_envs", args.num_envs)
        if args.task is None:
            args.task = task_of_run(args.load_run)
        env, runner, ckpt, run_dir = load_run(
            args.task,
            args.load_run,
            checkpoint=args.checkpoint,
            log_root=args.log_root,
            device=args.device,
            num_envs=args.num_envs,
            seed=args.seed,
            hold_command=args.command is not None,
            sets=args.set,
            teacher=args.teacher,
        )
        if args.export:
            export_run(args, runner, ckpt, run_dir)
            return 0
        place(env, args.terrain, args.level, args.command)
    except (RunError, DeployError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    policy = runner.get_inference_policy(device=env.device)
    video = EnvVideo(env) if args.video else None
    stats = rollout(env, policy, args.steps or env.max_episode_length, video.capture if video else None)
    print(f"checkpoint: {ckpt}")
    print(json.dumps({k: v for k, v in stats.items() if k != "per_episode_tracking_error"}))
    if video is not None and video.frames:
        write_video(args.video, video.frames, fps=int(round(1.0 / env.dt)))
        print(f"video: {args.video} ({len(video.frames)} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
