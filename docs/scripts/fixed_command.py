"""Shared by the rollout diagnostics here: a run's deterministic policy under one held command.

``parser(doc, steps)`` gives the common arguments (run, --task, --num_envs, --steps, --warmup,
--level, --seed, --set, --stochastic, --mirrored, --symmetrized); ``load(a, cmd)`` builds the run's
env on the CPU with the ``--set`` items, places the robots on ``--level``, holds the velocity command
``cmd`` (no resampling; ``None``: the env's own command sampling) and returns ``(env, policy)``, or
``(env, policy, runner)`` with ``with_runner=True``. The policy returns the distribution's mean, or
with ``--stochastic`` a sample of it, as in training (at the run's std, or at ``--std`` on every
joint). With ``--mirrored`` it is the policy's left-right mirror image, ``M_a(pi(M_o(obs)))``
(``envs.mdp.symmetry``): on the mirror-symmetric robot a turn the policy learned comes out the
other way round, so a drift it shares with the policy comes from the env, not from the policy.
With ``--symmetrized`` it is the mean of the two, ``(pi(obs) + M_a(pi(M_o(obs)))) / 2``: symmetric
by construction, so it cannot turn on its own (with ``--stochastic`` each half draws its own sample).
"""

import argparse
import functools
import sys
import types
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def parser(doc: str, steps: int) -> argparse.ArgumentParser:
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


def add_forward(p: argparse.ArgumentParser) -> None:
    """Add ``--forward VX [VX ...]``: hold these forward commands (vy = yaw = 0) instead of a script's own."""
    p.add_argument(
        "--forward", type=float, nargs="+", metavar="VX", help="hold these forward commands (vy = yaw = 0) instead"
    )


def commands(a: argparse.Namespace, default) -> list[list[float]]:
    """The commands to hold: ``[vx, 0, 0]`` per ``--forward`` value, else the script's ``default``."""
    return [[vx, 0.0, 0.0] for vx in a.forward] if getattr(a, "forward", None) else list(default)


def load(a: argparse.Namespace, cmd: list[float] | None, with_runner: bool = False):
    import play
    from cfg.overrides import apply_overrides

    args = types.SimpleNamespace(
        task=a.task,
        load_run=a.run,
        checkpoint=None,
        log_root="logs",
        device="cpu",
        num_envs=a.num_envs,
        seed=a.seed,
        command=cmd,
        teacher=None,
        terrain="any",
        level=a.level,
    )
    env, runner, _, _ = play.load_run(args, lambda c: apply_overrides({"env": c}, a.overrides))
    play.place(env, args)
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


def mirrored(policy):
    """The left-right mirror image of ``policy`` (obs TensorDict -> actions ``(N, 12)``):
    ``obs -> M_a(policy(M_o(obs)))``, with the maps of ``envs.mdp.symmetry``."""
    from envs.mdp import symmetry as S

    return lambda obs, **kw: S.mirror_actions(policy(S.mirror_obs(obs), **kw))


def symmetrized(policy):
    """The mean of ``policy`` and its mirror image: ``obs -> (policy(obs) + mirrored(policy)(obs)) / 2``,
    left-right symmetric by construction (``mirrored`` of it is itself)."""
    m = mirrored(policy)
    return lambda obs, **kw: 0.5 * (policy(obs, **kw) + m(obs, **kw))
