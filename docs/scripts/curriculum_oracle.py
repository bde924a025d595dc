"""Kinematic Monte-Carlo of the terrain curriculum under a task's own command sampling (no physics).

Robots that move at ``--speed`` of their commanded planar velocity (along their own heading) and
turn at ``--turn`` of their commanded yaw rate, for whole episodes of the task's length. The
commands come from the env's own sampler (``envs.mdp.commands.VelocityCommands``: the task's
ranges, standing and forward-only shares, heading mode, resampling timer) and the verdict from the
env's own rules (``envs.mdp.curriculum.TerrainCurriculum.moves``: ``terrain.promotion`` and
``terrain.demotion``); each robot spawns at its block centre plus the env's random offset, at a
random heading. Prints, per forward range and tracking quality, the share of episodes promoted
and demoted, the net move per episode (promoted minus demoted: where a policy's net is 0 the mean
terrain level of training stays) and the mean commanded displacement (the commands integrated
along the robot's own heading, as the env's demotion rule reads them: at ``--turn 1`` a perfect
tracker's end point from its spawn, below 1 the straighter path of the robot's own turns).

``--forward`` sets the forward command range (the command curriculum's ``forward_range``; under
``commands.curriculum_axes="all"`` also the backward and lateral range); ``--lateral`` and ``--yaw``
set the backward / lateral and the yaw-rate ranges (default: the task's initial ones), as the
default's ``"forward_first"`` curriculum widens them once the forward range is at its limit. A ``--turn`` below 1 is a
policy that under-turns: its paths run straighter than commanded.

    python docs/scripts/curriculum_oracle.py                                   # the default recipe
    python docs/scripts/curriculum_oracle.py --set env.commands.heading_command=true
    python docs/scripts/curriculum_oracle.py --set env.terrain.promotion=commanded
    python docs/scripts/curriculum_oracle.py --task casbot_teacher_paper --forward 0.5 1.5 --speed 1.0 0.7 0.4
    python docs/scripts/curriculum_oracle.py --forward 1.5 --lateral 1.0 --yaw 0.8   # forward_first, later
"""

from __future__ import annotations

import argparse
import math
from types import SimpleNamespace

import torch

from cfg import get_task
from cfg.overrides import apply_overrides
from envs.config import EnvCfg
from envs.mdp.commands import VelocityCommands
from envs.mdp.curriculum import TerrainCurriculum
from envs.mdp.math import rotate_xy_by_yaw


def episode(
    cfg: EnvCfg,
    forward: float,
    speed: float,
    turn: float,
    n: int,
    lateral: float | None = None,
    yaw: float | None = None,
) -> dict[str, float]:
    """One episode of ``n`` kinematic robots; the verdict's shares and the mean commanded displacement [m].

    ``lateral``, ``yaw``: the backward / lateral range [m/s] and the yaw-rate range [rad/s] (None:
    the task's initial ones); under ``commands.curriculum_axes = "all"`` the first is the forward
    range itself."""
    dt = cfg.sim.dt * cfg.sim.decimation
    dev = torch.device("cpu")
    cmds = VelocityCommands(cfg.commands, n, dt, dev)
    if lateral is not None and cmds.lin_range is cmds.forward_range and lateral != forward:
        raise ValueError(f"--lateral {lateral} under curriculum_axes 'all' is the forward range ({forward})")
    if lateral is not None:
        cmds.lin_range.fill_(lateral)
    if yaw is not None:
        cmds.yaw_range.fill_(yaw)
    cmds.forward_range.fill_(forward)
    t = cfg.terrain
    grid = SimpleNamespace(origins=torch.zeros(t.num_levels, t.num_terrains, 3))  # every block centred at 0
    cur = TerrainCurriculum(t, grid, n, cfg.episode_length_s, 0, dev)
    r = cfg.spawn_xy_range
    xy = (torch.rand(n, 2) * 2 - 1) * r
    yaw = (torch.rand(n) * 2 - 1) * torch.pi
    everyone = torch.ones(n, dtype=torch.bool)
    cur.start_episodes(everyone, xy)
    steps = math.ceil(cfg.episode_length_s / dt)  # the env's max_episode_length
    for k in range(steps):
        if k == 0:
            cmds.resample(everyone)
        else:
            cmds.resample(cmds.due(torch.full((n,), k)))
        if cfg.commands.heading_command:
            cmds.update_heading(yaw)
        c = cmds.commands
        yaw = yaw + dt * turn * c[:, 2]
        xy = xy + dt * speed * rotate_xy_by_yaw(c[:, None, :2], yaw)[:, 0]
        cur.integrate(c, yaw, dt)  # as the env: the step's command along the heading after the step
    up, down = cur.moves(xy, cmds.commands)
    return {
        "up": up.float().mean().item(),
        "down": down.float().mean().item(),
        "path": torch.linalg.vector_norm(cur.cmd_path, dim=1).mean().item(),
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="casbot_teacher")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="env.* items")
    ap.add_argument("--forward", type=float, nargs="+", help="forward ranges [m/s] (default: initial, 1, limit)")
    ap.add_argument("--speed", type=float, nargs="+", default=[1.0, 0.7], help="planar speed / command")
    ap.add_argument("--turn", type=float, nargs="+", default=[1.0, 0.3], help="yaw rate / command")
    ap.add_argument("--lateral", type=float, help="backward and lateral range [m/s] (default: the task's initial)")
    ap.add_argument("--yaw", type=float, help="yaw-rate range [rad/s] (default: the task's initial)")
    ap.add_argument("--num", type=int, default=20_000, help="robots per row")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    cfg = get_task(a.task).env_cfg()
    apply_overrides({"env": cfg}, a.overrides)
    forwards = a.forward or [cfg.commands.init_lin_vel, 1.0, cfg.commands.lin_vel_limit]
    c, t = cfg.commands, cfg.terrain
    mode = "heading" if c.heading_command else "yaw-rate"
    lateral = c.init_lin_vel if a.lateral is None else a.lateral
    if c.curriculum_axes == "all":  # one range for every linear axis: each row's forward range
        lateral = "= the forward range,"
    else:
        lateral = f"{lateral} m/s,"
    print(
        f"{a.task} {' '.join(a.overrides)}: {mode} commands, yaw range {c.init_yaw if a.yaw is None else a.yaw} "
        f"rad/s, backward / lateral range {lateral} shares standing "
        f"{c.standing_share} / forward {c.forward_share}; promotion {t.promotion!r}, demotion {t.demotion!r}"
    )
    print("| forward range | speed / command | yaw rate / command | up | down | net | commanded displacement |")
    print("|---|---|---|---|---|---|---|")
    for fwd in forwards:
        for f in a.speed:
            for g in a.turn:
                torch.manual_seed(a.seed)
                try:
                    r = episode(cfg, fwd, f, g, a.num, a.lateral, a.yaw)
                except ValueError as e:
                    ap.error(str(e))
                net = r["up"] - r["down"]
                shares = f"{r['up']:.2f} | {r['down']:.2f} | {net:+.2f}"
                print(f"| {fwd:.1f} m/s | {f:.0%} | {g:.0%} | {shares} | {r['path']:.1f} m |")


if __name__ == "__main__":
    main()
