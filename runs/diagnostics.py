"""Shared by the rollout diagnostics in ``docs/scripts/``: their arguments and the policy they roll out.

Held-command diagnostics (``command_response``, ``reward_budget``, ``promotion_rate``):
``held_parser(doc, steps)`` gives the common arguments (run, --task, --num_envs, --steps, --warmup,
--level, --seed, --set, --stochastic, --std, --mirrored, --symmetrized); ``load_held(a, cmd)``
builds the run's env on the CPU with the ``--set`` items, places the robots on ``--level``, holds
the velocity command ``cmd`` (no resampling; ``None``: the env's own command sampling) and returns
``(env, policy)``, or ``(env, policy, runner)`` with ``with_runner=True``. The policy returns the
distribution's mean, or with ``--stochastic`` a sample of it, as in training (at the run's std, or
at ``--std`` on every joint). With ``--mirrored`` it is the policy's left-right mirror image,
``M_a(pi(M_o(obs)))`` (``envs.mdp.symmetry``): on the mirror-symmetric robot a turn the policy
learned comes out the other way round, so a drift it shares with the policy comes from the env, not
from the policy. With ``--symmetrized`` it is the mean of the two, ``(pi(obs) + M_a(pi(M_o(obs)))) / 2``:
symmetric by construction, so it cannot turn on its own (with ``--stochastic`` each half draws its
own sample).

Evaluation-rollout diagnostics (``falls_by_command``, ``footholds``): ``add_rollout_args`` and
``rollout_from_args`` give ``evaluate.py``'s rollout of one run (``runs.evaluation``).
"""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Callable, Sequence
from typing import Any

from runs import RunError
from runs.evaluation import COMMAND_RANGE, check_sets, load_for_rollout, parse_runs
from runs.loading import load_run, place


# ---------------------------------------------------------------------- held-command diagnostics
def held_parser(doc: str, steps: int) -> argparse.ArgumentParser:
    """The common arguments of a held-command diagnostic (``doc``'s first line describes it)."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("run", help="run folder or teacher pack")
    p.add_argument("--task", default="casbot_teacher")
    p.add_argument("--num_envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=steps)
    p.add_argument("--warmup", type=int, default=50)
    p.add_argument("--level", type=int, default=0)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="env.* items")
    p.add_argument(
        "--stochastic",
        action="store_true",
        help="sample the actions from the policy's distribution, as in training (default: its mean)",
    )
    p.add_argument("--std", type=float, default=None, help="with --stochastic: sample at this std on every joint")
    side = p.add_mutually_exclusive_group()
    side.add_argument(
        "--mirrored",
        action="store_true",
        help="play the policy's left-right mirror image M_a(pi(M_o(obs))) (envs.mdp.symmetry)",
    )
    side.add_argument(
        "--symmetrized",
        action="store_true",
        help="play the mean of the policy and its mirror image (left-right symmetric by construction)",
    )
    return p


def add_held_commands(p: argparse.ArgumentParser) -> None:
    """Add ``--forward VX [VX ...]`` (vy = yaw = 0) and ``--command VX VY YAW`` (repeatable): hold
    these commands instead of a script's own."""
    p.add_argument(
        "--forward", type=float, nargs="+", metavar="VX", help="hold these forward commands (vy = yaw = 0) instead"
    )
    p.add_argument(
        "--command",
        type=float,
        nargs=3,
        action="append",
        metavar=("VX", "VY", "YAW"),
        help="hold this (vx [m/s], vy [m/s], yaw rate [rad/s]) command instead; repeatable, after --forward's",
    )


def held_commands(a: argparse.Namespace, default: Sequence[Sequence[float]]) -> list[list[float]]:
    """The commands to hold: ``[vx, 0, 0]`` per ``--forward`` value, then each ``--command``, else
    the script's ``default``."""
    cmds = [[vx, 0.0, 0.0] for vx in getattr(a, "forward", None) or []]
    cmds += [list(c) for c in getattr(a, "command", None) or []]
    return cmds or [list(c) for c in default]


def load_held(a: argparse.Namespace, cmd: Sequence[float] | None, with_runner: bool = False) -> tuple:
    """``(env, policy)`` (``with_runner``: ``(env, policy, runner)``) of the run ``a.run`` on the CPU
    under the held command ``cmd`` (see the module docstring)."""
    from cfg.overrides import apply_overrides

    env, runner, _, _ = load_run(
        a.task,
        a.run,
        device="cpu",
        num_envs=a.num_envs,
        seed=a.seed,
        hold_command=cmd is not None,
        env_overrides=lambda c: apply_overrides({"env": c}, a.overrides),
    )
    place(env, level=a.level, command=cmd)
    if cmd is not None:
        env.cfg.commands.resample_time_s = 1e9  # hold the command
    policy = runner.get_inference_policy(device=env.device)
    if getattr(a, "stochastic", False):
        if getattr(a, "std", None) is not None:  # scalar std (the runs here): unbounded, then filled
            policy.distribution.std_range = [1e-6, 1e6]
            policy.distribution.std_param.data.fill_(a.std)
        policy = functools.partial(policy, stochastic_output=True)
    if getattr(a, "mirrored", False):
        policy = mirrored(policy)
    elif getattr(a, "symmetrized", False):
        policy = symmetrized(policy)
    return (env, policy, runner) if with_runner else (env, policy)


def mirrored(policy: Callable) -> Callable:
    """The left-right mirror image of ``policy`` (obs TensorDict -> actions ``(N, 12)``):
    ``obs -> M_a(policy(M_o(obs)))``, with the maps of ``envs.mdp.symmetry``."""
    from envs.mdp import symmetry as S

    return lambda obs, **kw: S.mirror_actions(policy(S.mirror_obs(obs), **kw))


def symmetrized(policy: Callable) -> Callable:
    """The mean of ``policy`` and its mirror image: ``obs -> (policy(obs) + mirrored(policy)(obs)) / 2``,
    left-right symmetric by construction (``mirrored`` of it is itself)."""
    m = mirrored(policy)
    return lambda obs, **kw: 0.5 * (policy(obs, **kw) + m(obs, **kw))


# ---------------------------------------------------------------------- evaluation-rollout diagnostics
def add_rollout_args(p: argparse.ArgumentParser) -> None:
    """The arguments of a diagnostic over evaluate.py's rollout of one run."""
    p.add_argument("run", help="run folder, checkpoint file or teacher pack (with its config.json)")
    p.add_argument("--levels", type=int, nargs="+", default=[0])
    p.add_argument("--num_envs", type=int, default=768)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--command_range", type=float, default=COMMAND_RANGE)
    p.add_argument("--set", action="append", default=[], metavar="env.KEY=VALUE")
    p.add_argument("--device", default="cpu")
    p.add_argument("--seed", type=int, default=0)


def rollout_from_args(p: argparse.ArgumentParser, argv: list[str] | None = None) -> tuple[Any, Any, Any] | None:
    """``(args, env, policy)`` for evaluate.py's rollout of the run that ``p`` (with
    ``add_rollout_args``) parses from ``argv``, the task its config.json names; on bad input it
    prints one ``error:`` line and returns None (the script exits 2)."""
    a = p.parse_args(argv)
    try:
        ((_, task, _),) = parse_runs([a.run])
        env, runner, _ = load_for_rollout(
            task, a.run, a.num_envs, a.seed, a.command_range, a.device, check_sets(a.set, [task])
        )
    except RunError as e:
        print(f"error: {e}", file=sys.stderr)
        return None
    return a, env, runner.get_inference_policy(device=env.device)
