"""Train a registered task with rsl-rl.

    python train.py --task casbot_teacher                      # small CPU default / full scale on CUDA
    python train.py --task casbot_student --teacher RUN        # RUN: name under logs/casbot_teacher/, folder or .pt
    python train.py --task casbot_teacher --resume --load_run RUN [--checkpoint model_100.pt]
    python train.py --task casbot_teacher --init_from RUN_OR_PT --critic_warmup 20   # new run from trained weights
    torchrun --nproc_per_node=N train.py --task casbot_teacher --distributed --run_name RUN   # N GPUs

Logs go to ``logs/<task>/<run>/``: TensorBoard events, ``config.json`` (resolved env + agent
config), ``model_<it>.pt`` checkpoints (written atomically; the newest ``--keep_checkpoints`` stay).
Errors print one line and exit 2.

``--resume`` builds the env from the run's ``config.json`` (``cfg.records``), not from the task's
current defaults, so a run continues in the env it trained in; the agent config is the task's with
the run's recorded ``agent.*`` ``--set`` items replayed. This command's ``--set`` items go on top of
both, and ``config.json`` is rewritten where the resolved config differs from the record.
The work is ``runs.training`` (``build``, ``learn``); this script parses the flags.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from runs import RunError
from runs.training import TrainOptions, build, learn

ROOT = Path(__file__).resolve().parent


def parse_args(argv: list[str] | None = None) -> TrainOptions:
    """The command line as ``runs.training.TrainOptions``."""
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
    p.add_argument(
        "--run_name", default=None, help="the run folder's name under LOG_ROOT/<task>/ (letters, digits, ._-)"
    )
    p.add_argument("--resume", action="store_true", help="continue a run (--load_run) from its checkpoint")
    p.add_argument("--load_run", default=None)
    p.add_argument("--checkpoint", default=None, help="checkpoint file name inside the run (default: latest)")
    p.add_argument(
        "--init_from",
        default=None,
        help="start a new run from the weights of a run folder or checkpoint (full, or actor-only from "
        "python -m tmp_rsl.run_folder); iteration count, optimiser and curriculum start fresh",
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
    p.add_argument(
        "--save_interval",
        type=int,
        default=None,
        help="checkpoint at every N-th iteration and at the end (default: the config's 50, the run's own on --resume)",
    )
    p.add_argument(
        "--keep_checkpoints",
        type=int,
        default=None,
        metavar="N",
        help="keep the N newest model_<it>.pt of the run, remove older ones (default 5, the run's own on "
        "--resume; 0: keep all)",
    )
    p.add_argument(
        "--keep_every",
        type=int,
        default=None,
        metavar="M",
        help="also keep every checkpoint whose iteration is a multiple of M (default 0: none more)",
    )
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
    return TrainOptions(**vars(p.parse_args(argv)))


def main(argv: list[str] | None = None) -> int:
    opts = parse_args(argv)
    try:
        runner, log_dir, iterations = build(opts)
    except RunError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"training {opts.task} for {iterations} iterations, logging to {log_dir}")
    ran = learn(runner, iterations, opts.critic_warmup, opts.time_limit_min)
    print(f"done: {ran} iterations (last {runner.current_learning_iteration - 1}), {log_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
