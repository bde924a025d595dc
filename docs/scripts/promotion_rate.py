"""How a policy moves on the terrain curriculum: the promotion and demotion rates of one episode.

Rolls out a run's deterministic policy for one full episode (20 s; ``--steps`` shortens it) on one
``--level``, with the
env's own command sampling (uniform in the current ranges, resampled every 10 s), and applies the
curriculum's rules at the step before the time-out to every robot that neither fell nor reset:

- promoted: ended more than half a block (4 m) from its block's centre;
- demoted (by ``TerrainCfg.demotion``; the default recipe's ``"fell"``: it fell; the paper
  preset's ``"commanded_path"``: it fell, or it ended less than half as far from its spawn point as
  its commands, integrated along its own heading, asked for).

Both come from the env's own rule (``CasbotLocomotionEnv.terrain_moves``).

It also prints the fallen share, the mean distance from the block centre, the median ratio of
walked to commanded distance, the mean length of the commanded path, and the planar tracking
reward per second as a share of its maximum (the command curriculum's measure: the ranges widen
when the finished episodes' mean exceeds ``commands.curriculum_threshold``). Last, over all robots,
the shares whose first episode goes up and down, and their difference, the net move per episode:
for an episode that ended in a fall, the verdict is the env's at that step (it demotes a fall
unless the robot ended out of its block). Then the same episodes under each demotion rule
(``envs.mdp.curriculum.DEMOTIONS``: ``commanded_path``, ``legged_gym``, ``fell``), so one rollout
compares them.
A level is stable where up and down balance; the mean terrain level of training sits where they do.
The terminations of the whole rollout are counted by cause (base too low, tilt, pelvis contact).

    python docs/scripts/promotion_rate.py resources/teachers/casbot_teacher --level 0 --num_envs 64
    python docs/scripts/promotion_rate.py resources/teachers/casbot_teacher --set env.commands.heading_command=true
"""

from envs.mdp.curriculum import DEMOTIONS
from runs.diagnostics import held_parser, load_held


def watch_terminations(env, ended):
    """Wrap the env's termination check (tensor ops only, so a captured step records it too) to count
    the terminations of every step by cause, and to take the curriculum's verdict on each robot's
    first episode where it ends in a termination, before the reset moves the robot.

    ``ended (N,)`` bool: robots whose first episode has ended, updated in place by the caller after
    each step. Returns ``causes (3,)`` long (low base / tilt / pelvis contact; one fall may count
    under several; the three tests restate ``_check_termination``'s, which the env does not keep) and
    ``fell_moves (R, 2)`` long (first episodes that ended in a fall and go up / down, under each
    demotion rule of ``DEMOTIONS``: all but ``legged_gym`` demote a fall unless the robot ended out
    of its block)."""
    import torch

    tc = env.cfg.termination
    causes = torch.zeros(3, dtype=torch.long, device=env.device)
    fell_moves = torch.zeros(len(DEMOTIONS), 2, dtype=torch.long, device=env.device)
    check = env._check_termination

    def wrapped():
        terminated, time_outs, faults = check()
        low = env.base_height < tc.min_base_height
        tilt = (env.euler[:, :2].abs() > tc.max_tilt).any(dim=1)
        contact = env.base_contact_force > tc.base_contact_force
        causes.add_((torch.stack([low, tilt, contact]) & terminated).sum(dim=1))
        first = terminated & ~ended
        for i, rule in enumerate(DEMOTIONS):
            up, down = env.terrain_moves(terminated, rule)
            fell_moves[i].add_(torch.stack([first & up, first & down]).sum(dim=1))
        return terminated, time_outs, faults

    env._check_termination = wrapped
    return causes, fell_moves


def main() -> None:
    import torch

    p = held_parser(__doc__, steps=0)
    p.set_defaults(num_envs=64, seed=0)
    a = p.parse_args()
    env, policy = load_held(a, None)
    env.terrain_curriculum.tracks_path = True  # the walked / commanded ratio under every demotion rule
    obs = env.get_observations()
    reset = torch.zeros(env.num_envs, dtype=torch.bool, device=env.device)
    causes, fell_moves = watch_terminations(env, reset)
    steps = env.max_episode_length - 1  # the step before the time-out
    for _ in range(min(a.steps, steps) if a.steps > 0 else steps):
        with torch.inference_mode():
            obs, _, dones, _ = env.step(policy(obs))
        reset |= dones.bool()
    xy = env.base_pos[:, :2]
    dist = torch.linalg.vector_norm(xy - env.env_origins[:, :2], dim=1)
    walked = torch.linalg.vector_norm(xy - env.spawn_xy, dim=1)
    path = torch.linalg.vector_norm(env.cmd_path, dim=1)
    ok = ~reset
    n = int(ok.sum())
    ratio = float((walked / path.clamp(min=1e-3))[ok].median())
    # the command curriculum's measure: planar tracking reward per second of these episodes, as a share
    # of its maximum (the ranges widen when it exceeds commands.curriculum_threshold)
    secs = (env.episode_length_buf.float() * env.dt).clamp(min=env.dt)
    tracking = float((env.episode_sums["tracking_lin_vel"] / secs)[ok].mean() / env.curriculum_max_per_s)

    # every robot's first episode, with the verdict on those that ended in a fall taken at the fall,
    # under each demotion rule: where up and down balance, the mean level of training stays
    rows = {}
    for i, rule in enumerate(DEMOTIONS):
        u, d = env.terrain_moves(None, rule)
        f_up, f_down = fell_moves[i].tolist()
        share_up, share_down = ((int((m & ok).sum()) + f) / env.num_envs for m, f in ((u, f_up), (d, f_down)))
        rows[rule] = (u, d, f_up, f_down, share_up, share_down)
    up, down, fell_up, fell_down, all_up, all_down = rows[env.cfg.terrain.demotion]  # the env's own rule
    print(
        f"level {a.level}: {n} of {env.num_envs} robots ran the full episode ({int(reset.sum())} fell or reset); "
        f"of those: promoted {float(up[ok].float().mean()):.2f}, demoted {float(down[ok].float().mean()):.2f}; "
        f"distance from the block centre {float(dist[ok].mean()):.2f} m (half a block: "
        f"{env.cfg.terrain.block_size / 2:.1f} m); walked / commanded {ratio:.2f} "
        f"(median); commanded path {float(path[ok].mean()):.2f} m; planar tracking {tracking:.3f} of its maximum "
        f"(the command ranges widen above {env.cfg.commands.curriculum_threshold}); of all robots, with the "
        f"falls' verdicts at the fall ({fell_up} up, {fell_down} down): up {all_up:.2f}, down {all_down:.2f}, "
        f"net {all_up - all_down:+.2f} levels per episode"
    )
    for rule, (u, d, _, _, r_up, r_down) in rows.items():  # the same episodes under each demotion rule
        print(
            f"  demotion {rule!r}: full episodes promoted {float(u[ok].float().mean()):.2f}, demoted "
            f"{float(d[ok].float().mean()):.2f}; of all robots up {r_up:.2f}, down {r_down:.2f}, "
            f"net {r_up - r_down:+.2f}"
        )
    c = causes.tolist()
    print(f"terminations by cause (one may count under several): base low {c[0]}, tilt {c[1]}, pelvis contact {c[2]}")


if __name__ == "__main__":
    main()
