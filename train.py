"""Train a registered task with rsl-rl.

    python train.py --task casbot_teacher                      # small CPU default / full scale on CUDA
    python train.py --task casbot_student --teacher RUN        # RUN: name under logs/casbot_teacher/, folder or .pt
    python train.py --task casbot_teacher --resume --load_run RUN [--checkpoint model_100.pt]
    python train.py --task casbot_teacher --init_from RUN_OR_PT --critic_warmup 20   # new run from trained weights
    torchrun --nproc_per_node=N train.py --task casbot_teacher --distributed --run_name RUN   # N GPUs

Logs go to ``logs/<task>/<run>/``: TensorBoard events, ``config.json`` (resolved env + agent
config), ``model_<it>.pt`` checkpoints (written atomically). Errors print one line and exit 2.

``--resume`` builds the env from the run's ``config.json`` (``cfg.records``), not from the task's
current defaults, so a run continues in the env it trained in; the agent config is the task's with
the run's recorded ``agent.*`` ``--set`` items replayed. This command's ``--set`` items go on top of
both, and ``config.json`` is rewritten where the resolved config differs from the record.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import json
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cfg import Task
    from cfg.casbot import EnvCfg

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

# Full scale on CUDA, a small default that finishes on a CPU-only machine.
GPU_DEFAULTS = {"num_envs": 4096, "max_iterations": None, "levels": 20}
CPU_DEFAULTS = {"num_envs": 8, "max_iterations": 3, "levels": 2}


INIT_FROM_LOAD_CFG = {
    "actor": True,
    "critic": True,
    "optimizer": False,
    "iteration": False,
    "aux": False,
    "discriminator": False,
}
"""What ``--init_from`` loads (``AtomicOnPolicyRunner.load`` drops the critic of actor-only packs)."""


class CliError(Exception):
    pass


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", required=True)
    p.add_argument(
        "--num_envs",
        type=int,
        default=None,
        help="worlds per GPU (default: 4096 on CUDA, 8 on CPU, the run's own on --resume)",
    )
    p.add_argument("--max_iterations", type=int, default=None)
    p.add_argument("--device", default=None, help="cuda:0 / cpu (default: cuda if available)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--run_name", default=None)
    p.add_argument("--resume", action="store_true", help="continue a run (--load_run) from its checkpoint")
    p.add_argument("--load_run", default=None)
    p.add_argument("--checkpoint", default=None, help="checkpoint file name inside the run (default: latest)")
    p.add_argument(
        "--init_from",
        default=None,
        help="start a new run from the weights of a run folder or checkpoint (full, or actor-only from "
        "python -m tmp_rsl.teacher); iteration count, optimiser and curriculum start fresh",
    )
    p.add_argument(
        "--critic_warmup",
        type=int,
        default=0,
        help="first N iterations update only the critic (for --init_from an actor without its critic)",
    )
    p.add_argument("--headless", action="store_true", help="accepted for legged_gym parity; training never renders")
    p.add_argument("--teacher", default=None, help="teacher run (student tasks)")
    p.add_argument("--teacher_checkpoint", default=None)
    p.add_argument(
        "--terrain_levels",
        type=int,
        default=None,
        help="terrain levels (default: 20 on CUDA, 2 on CPU, the run's own on --resume)",
    )
    p.add_argument("--log_root", default=str(ROOT / "logs"))
    p.add_argument("--save_interval", type=int, default=None)
    p.add_argument(
        "--time_limit_min", type=float, default=None, help="stop (with a checkpoint) before this many minutes"
    )
    p.add_argument(
        "--distributed",
        action="store_true",
        help="multi-GPU under torchrun: one env per rank on cuda:LOCAL_RANK, NCCL gradient all-reduce",
    )
    p.add_argument(
        "--tf32",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="TF32 tensor-core matmuls on CUDA (default on, or what the resumed run used; --no-tf32 for full float32)",
    )
    p.add_argument(
        "--cuda_graph_update",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="TMP student: replay the mini-batch update as one CUDA graph (default: the config's "
        "TMPStudentCfg.cuda_graph_update)",
    )
    p.add_argument(
        "--mixed_precision",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="bfloat16 autocast of the PPO-family update (rsl-rl's use_mixed_precision; default: the config's, off)",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config field (repeatable): env.<path> into the task's EnvCfg, agent.<path> into its "
        "RunnerCfg; VALUE is JSON (e.g. --set env.rewards.only_positive=false --set "
        "agent.algorithm.learning_rate=5e-4); recorded in config.json. --resume continues in the env the run "
        "recorded and replays its agent.* items, with this command's items on top",
    )
    return p.parse_args(argv)


def pick_device(arg: str | None) -> str:
    import torch

    if arg is None:
        return "cuda:0" if torch.cuda.is_available() else "cpu"
    if arg.startswith("cuda") and not torch.cuda.is_available():
        raise CliError(f"--device {arg}: CUDA is not available on this machine")
    if not (arg == "cpu" or arg.startswith("cuda")):
        raise CliError(f"--device must be 'cpu' or 'cuda[:i]', got {arg!r}")
    return arg


def distributed_setup(args: argparse.Namespace) -> tuple[int, int, int]:
    """``(rank, world_size, local_rank)`` from torchrun's env vars, checked against ``--distributed``.

    Single process: ``(0, 1, 0)``. With ``--distributed`` each rank gets device ``cuda:LOCAL_RANK``,
    seed ``seed + rank`` and env offset ``rank * num_envs`` (terrain columns spread over ranks);
    rsl-rl's runner then joins the NCCL process group and all-reduces the gradients.
    """
    import torch

    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    if world > 1 and not args.distributed:
        raise CliError(f"WORLD_SIZE={world} is set (torchrun?): pass --distributed to train on several GPUs")
    if not args.distributed:
        return 0, 1, 0
    if not torch.cuda.is_available():
        raise CliError("--distributed needs CUDA GPUs (NCCL); this machine has none")
    if local >= torch.cuda.device_count():
        raise CliError(f"LOCAL_RANK={local} but only {torch.cuda.device_count()} GPU(s) are visible")
    if args.device not in (None, f"cuda:{local}"):
        raise CliError(f"--device {args.device} conflicts with LOCAL_RANK={local} (leave --device out)")
    if not args.resume and not args.run_name:
        raise CliError("--distributed needs --run_name (all ranks must agree on the run folder)")
    return rank, world, local


def _resume_dir(args: argparse.Namespace, task_dir: Path) -> Path:
    """The run folder ``--load_run`` names: a folder path as given, else a run name under ``task_dir``."""
    return Path(args.load_run) if Path(args.load_run).is_dir() else task_dir / args.load_run


def _recorded_config(args: argparse.Namespace, task_dir: Path, task: str) -> dict:
    """The ``config.json`` of the run ``--resume`` continues (``{}`` for a new run, or where the run
    folder is missing: build then names what is wrong). A folder whose record cannot be read, or
    that was trained as another task, raises ``CliError``."""
    if not args.resume or not args.load_run or not _resume_dir(args, task_dir).is_dir():
        return {}
    from cfg.records import RecordError, read_record

    try:
        recorded = read_record(_resume_dir(args, task_dir))
    except RecordError as e:
        raise CliError(f"--load_run {args.load_run}: {e}") from e
    if recorded.get("task", task) != task:
        raise CliError(f"--load_run {args.load_run}: the run was trained as {recorded.get('task')!r}, not {task!r}")
    return recorded


def _env_cfg(args: argparse.Namespace, task: Task, recorded: dict, defaults: dict, task_dir: Path) -> EnvCfg:
    """The env config of this run before its ``--set`` items: a resumed run's recorded env (its
    own env count and terrain grid included), else the task's with the device's defaults; then
    ``--num_envs`` / ``--terrain_levels`` where given."""
    if recorded:
        from cfg.records import RecordError, env_from_record

        try:
            env_cfg = env_from_record(
                recorded["env"], task.env_cfg(), source=str(_resume_dir(args, task_dir) / "config.json")
            )
        except RecordError as e:
            raise CliError(str(e)) from e
    else:
        env_cfg = task.env_cfg()
        env_cfg.num_envs = defaults["num_envs"]
        env_cfg.terrain.num_levels = min(defaults["levels"], env_cfg.terrain.num_levels)
    if args.num_envs is not None:
        env_cfg.num_envs = args.num_envs
    if args.terrain_levels is not None:
        if args.terrain_levels < 1:
            raise CliError(f"--terrain_levels must be >= 1, got {args.terrain_levels}")
        env_cfg.terrain.num_levels = args.terrain_levels
    return env_cfg


def env_dims(env) -> dict[str, int]:
    return {k: int(v.shape[-1]) for k, v in env.get_observations().items()}


def build(args: argparse.Namespace):
    """Resolve task, device, configs, env and runner. Returns ``(runner, log_dir, iterations)``."""
    from cfg import UnknownTaskError, get_task

    try:
        task = get_task(args.task)
    except UnknownTaskError as e:
        raise CliError(str(e)) from e
    rank, world, local = distributed_setup(args)
    device = f"cuda:{local}" if args.distributed else pick_device(args.device)
    defaults = GPU_DEFAULTS if device.startswith("cuda") else CPU_DEFAULTS
    task_dir = Path(args.log_root) / task.name
    recorded = _recorded_config(args, task_dir, task.name)
    # a resume continues in the env the run recorded (not today's defaults), its env count and
    # terrain grid included (a CPU resume of a 20-level run must not fall back to 2 levels)
    env_cfg = _env_cfg(args, task, recorded, defaults, task_dir)
    env_cfg.seed = args.seed + rank
    agent_cfg = task.agent_cfg()
    from cfg.overrides import OverrideError, apply_overrides, jsonable

    # the agent config is the task's with the run's recorded agent.* items replayed; this
    # command's --set items go on top of both (a later item wins)
    trained = [o for o in recorded.get("overrides", []) if o.startswith("agent.")]
    try:
        apply_overrides({"agent": agent_cfg}, trained)
    except OverrideError as e:
        raise CliError(f"--load_run {args.load_run}: its recorded --set no longer applies: {e}") from e
    try:
        overrides = list(recorded.get("overrides", [])) + apply_overrides(
            {"env": env_cfg, "agent": agent_cfg}, args.overrides
        )
        agent_cfg.to_dict()  # validates combinations (symmetry_cfg on a non-PPO algorithm, ...)
    except (OverrideError, ValueError) as e:
        raise CliError(str(e)) from e
    if env_cfg.num_envs < 1:
        raise CliError(f"--num_envs must be >= 1, got {env_cfg.num_envs}")
    env_cfg.env_id_offset = rank * env_cfg.num_envs
    iterations = (
        args.max_iterations
        if args.max_iterations is not None
        else (defaults["max_iterations"] or agent_cfg.max_iterations)
    )
    if iterations < 1:
        raise CliError(f"--max_iterations must be >= 1, got {iterations}")
    if args.time_limit_min is not None and args.time_limit_min <= 0:
        raise CliError(f"--time_limit_min must be > 0, got {args.time_limit_min}")
    if args.critic_warmup < 0:
        raise CliError(f"--critic_warmup must be >= 0, got {args.critic_warmup}")
    if args.init_from and args.resume:
        raise CliError("--init_from starts a new run; --resume continues one: use one of them")
    init_ckpt = None
    if args.init_from:
        from tmp_rsl.teacher import TeacherError, latest_checkpoint

        p = Path(args.init_from)
        if not p.exists():
            raise CliError(f"--init_from {args.init_from}: no such run folder or checkpoint")
        try:
            init_ckpt = latest_checkpoint(p) if p.is_dir() else p
        except TeacherError as e:
            raise CliError(str(e).replace("teacher run", "--init_from run")) from e
    if args.save_interval:
        agent_cfg.save_interval = args.save_interval
    # per-run algorithm switches: (flag value, config field, what the field belongs to). A resume
    # keeps the switches the run was started with (its config.json) unless the flag is given again.
    recorded_alg = (recorded.get("agent") or {}).get("algorithm") or {}
    for flag, value, field, owner in (
        ("--cuda_graph_update", args.cuda_graph_update, "cuda_graph_update", "the TMP student's update"),
        ("--mixed_precision", args.mixed_precision, "use_mixed_precision", "PPO-family updates"),
    ):
        if value is None:
            value = recorded_alg.get(field)
            if not isinstance(value, bool) or not hasattr(agent_cfg.algorithm, field):
                continue
        if not hasattr(agent_cfg.algorithm, field):
            raise CliError(f"{flag} applies to {owner}, not to task {task.name}")
        setattr(agent_cfg.algorithm, field, value)
    if task.needs_teacher and not args.teacher:
        raise CliError(f"task {task.name} needs --teacher RUN (a run of {task.teacher_task})")

    log_root = Path(args.log_root)
    task_dir = log_root / task.name
    resume_ckpt = None
    if args.resume:
        if not args.load_run:
            raise CliError("--resume needs --load_run RUN")
        log_dir = _resume_dir(args, task_dir)
        if not log_dir.is_dir():
            raise CliError(f"--load_run {args.load_run}: no run folder {log_dir}")
        from tmp_rsl.teacher import TeacherError, latest_checkpoint

        try:
            resume_ckpt = log_dir / args.checkpoint if args.checkpoint else latest_checkpoint(log_dir)
        except TeacherError as e:
            raise CliError(str(e).replace("teacher run", "run")) from e
        if not resume_ckpt.is_file():
            raise CliError(f"checkpoint {resume_ckpt} not found")
    else:
        stamp = _dt.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
        log_dir = task_dir / (args.run_name or stamp)
        if rank == 0 and log_dir.exists() and any(log_dir.iterdir()):
            raise CliError(f"run folder {log_dir} exists already: choose another --run_name or --resume")

    import torch

    from envs.locomotion_env import CasbotLocomotionEnv
    from tmp_rsl.runners import AtomicOnPolicyRunner, TMPRunner

    torch.manual_seed(args.seed + rank)
    if args.tf32 is None:  # a resume keeps the run's recorded choice; a new run defaults to on
        args.tf32 = bool(recorded.get("tf32", True))
    torch.backends.cuda.matmul.allow_tf32 = args.tf32
    torch.backends.cudnn.allow_tf32 = args.tf32
    try:
        env = CasbotLocomotionEnv(env_cfg, device)
    except ValueError as e:  # the env validates its config (terrain proportions, observation groups, ...)
        raise CliError(f"invalid env config: {e}") from e
    dims = env_dims(env)
    agent_cfg.run_name = log_dir.name
    train_cfg = agent_cfg.to_dict()
    train_cfg["seed"] = args.seed + rank
    for on, key in (
        (train_cfg["algorithm"].get("symmetry_cfg"), "agent.algorithm.symmetry_cfg"),
        (agent_cfg.symmetric_actor.enabled, "agent.symmetric_actor"),
    ):
        if on:
            from envs.mdp.symmetry import check_env

            try:
                check_env(env)
            except ValueError as e:
                raise CliError(f"{key}: {e}") from e
    runner_cls = AtomicOnPolicyRunner
    if task.needs_teacher:
        from tmp_rsl.teacher import TeacherError, load_teacher_spec, resolve_teacher

        try:
            t_dir, t_ckpt = resolve_teacher(
                args.teacher, log_root / (task.teacher_task or "casbot_teacher"), args.teacher_checkpoint
            )
            train_cfg["teacher"] = load_teacher_spec(t_dir, t_ckpt, dims, env.num_actions)
        except TeacherError as e:
            raise CliError(str(e)) from e
        runner_cls = TMPRunner

    config = {
        "task": task.name,
        "device": device,
        "agent": {k: v for k, v in train_cfg.items() if k != "teacher"},
        "teacher": (train_cfg.get("teacher") or {}).get("path"),
        "env": jsonable(dataclasses.asdict(env_cfg)),
        "obs_dims": dims,
        "num_actions": env.num_actions,
        "overrides": overrides,
    }
    config["world_size"] = world
    config["tf32"] = args.tf32
    if rank == 0:
        log_dir.mkdir(parents=True, exist_ok=True)
    # a resume records the config it now trains with where that differs from the record (new --set
    # items, flags, env size, fields the record lacked)
    if rank == 0 and (not args.resume or json.loads(json.dumps(config, default=str)) != recorded):
        tmp = log_dir / "config.json.tmp"
        tmp.write_text(json.dumps(config, indent=2, default=str))
        os.replace(tmp, log_dir / "config.json")
    # rank 0 alone writes logs and checkpoints (rsl-rl also disables the logger on the other ranks)
    runner = runner_cls(env, train_cfg, log_dir=str(log_dir) if rank == 0 else None, device=device)
    if init_ckpt is not None:
        try:  # weights only: a new run keeps its own iteration count, optimiser and curricula
            runner.load(str(init_ckpt), load_cfg=INIT_FROM_LOAD_CFG, map_location=device)
        except Exception as e:
            raise CliError(f"cannot start from {init_ckpt}: {type(e).__name__}: {e}") from e
        print(f"weights from {init_ckpt}")
    if resume_ckpt is not None:
        try:
            runner.load(str(resume_ckpt), restore_env=True)
        except Exception as e:
            raise CliError(f"cannot resume from {resume_ckpt}: {type(e).__name__}: {e}") from e
        runner.current_learning_iteration += 1
        if args.max_iterations is None:  # resume runs to the task's total, not total + more
            iterations = max(1, iterations - runner.current_learning_iteration)
    return runner, log_dir, iterations


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        runner, log_dir, iterations = build(args)
    except CliError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"training {args.task} for {iterations} iterations, logging to {log_dir}")
    limit = args.time_limit_min * 60.0 if args.time_limit_min else None
    # random episode lengths also on resume: the env restarts every world, and synchronised episodes
    # would time out together and bias the first iterations' episode statistics
    ran = 0
    t0 = time.monotonic()
    if args.critic_warmup:
        from tmp_rsl.runners import frozen_actor

        with frozen_actor(runner.alg):
            ran = runner.learn_for(min(args.critic_warmup, iterations), time_limit_s=limit, init_at_random_ep_len=True)
        print(f"critic warm-up: {ran} iterations with the actor frozen")
    if ran < iterations and (limit is None or time.monotonic() - t0 < limit):
        rest = None if limit is None else limit - (time.monotonic() - t0)
        ran += runner.learn_for(iterations - ran, time_limit_s=rest, init_at_random_ep_len=ran == 0)
    writer = runner.logger.writer
    if writer is not None and hasattr(writer, "close"):
        writer.close()  # flush the last TensorBoard events before the process ends
    print(f"done: {ran} iterations (last {runner.current_learning_iteration - 1}), {log_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
