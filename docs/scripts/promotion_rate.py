"""How a policy moves on the terrain curriculum: the promotion and demotion rates of one episode.

Rolls out a run's deterministic policy for one full episode (20 s; ``--steps`` shortens it) on one
``--level``, with the
env's own command sampling (uniform in the current ranges, resampled every 10 s), and applies the
curriculum's rules at the step before the time-out to every robot that neither fell nor reset:

- promoted: ended more than half a block (4 m) from its block's centre;
- demoted (by ``TerrainCfg.demotion``; the default ``"commanded_path"``): not promoted, and ended
  less than half as far from its spawn point as its commands, integrated along its own heading,
  asked for.

Both come from the env's own rule (``CasbotLocomotionEnv.terrain_moves``).

It also prints the fallen share, the mean distance from the block centre, the median ratio of
walked to commanded distance, the mean length of the commanded path, and the planar tracking
reward per second as a share of its maximum (the command curriculum's measure: the ranges widen
when the finished episodes' mean exceeds ``commands.curriculum_threshold``). A level is stable where
up and down balance; the mean terrain level of training sits where they do.

    python docs/scripts/promotion_rate.py resources/teachers/casbot_teacher --level 0 --num_envs 64
    python docs/scripts/promotion_rate.py resources/teachers/casbot_teacher --set env.commands.heading_command=true
"""

import fixed_command


def main() -> None:
    import torch

    p = fixed_command.parser(__doc__, steps=0)
    p.set_defaults(num_envs=64, seed=0)
    a = p.parse_args()
    env, policy = fixed_command.load(a, None)
    obs = env.get_observations()
    reset = torch.zeros(env.num_envs, dtype=torch.bool, device=env.device)
    steps = env.max_episode_length - 1  # the step before the time-out
    for _ in range(min(a.steps, steps) if a.steps > 0 else steps):
        with torch.inference_mode():
            obs, _, dones, _ = env.step(policy(obs))
        reset |= dones.bool()
    up, down = env.terrain_moves()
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
    tracking = float((env.episode_sums["tracking_lin_vel"] / secs)[ok].mean() / env.tracking_lin_vel_max_per_s)
    print(
        f"level {a.level}: {n} of {env.num_envs} robots ran the full episode ({int(reset.sum())} fell or reset); "
        f"of those: promoted {float(up[ok].float().mean()):.2f}, demoted {float(down[ok].float().mean()):.2f}; "
        f"distance from the block centre {float(dist[ok].mean()):.2f} m (half a block: "
        f"{env.cfg.terrain.block_size / 2:.1f} m); walked / commanded {ratio:.2f} "
        f"(median); commanded path {float(path[ok].mean()):.2f} m; planar tracking {tracking:.3f} of its maximum "
        f"(the command ranges widen above {env.cfg.commands.curriculum_threshold})"
    )


if __name__ == "__main__":
    main()
