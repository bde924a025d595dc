"""The terrain curriculum in a rollout without learning: how a policy's mean level moves.

Rolls out a run's policy (``--stochastic``: sampled as training does) from ``--level`` with the
terrain curriculum switched on, as in training (``play.py``'s loader switches it off), and prints
every 250 steps the mean level, the robots per level and the moves so far: promotions, demotions
from levels above 0, demotions on level 0 (which change nothing) and episode ends.

    python docs/scripts/curriculum_rollout.py logs/casbot_student/s15s --task casbot_student --stochastic
    python docs/scripts/curriculum_rollout.py resources/teachers/casbot_teacher --stochastic --std 0.5 \\
        --set env.commands.init_lin_vel=1.0 --steps 2000
"""

import fixed_command


def main() -> None:
    import torch

    p = fixed_command.parser(__doc__, steps=3000)
    p.set_defaults(num_envs=64, seed=0)
    a = p.parse_args()
    env, policy = fixed_command.load(a, None)
    env.cfg.terrain.curriculum = True  # read by every step's reset
    moves = torch.zeros(4, dtype=torch.long, device=env.device)  # up, down, down on level 0, ends
    update = env._update_terrain_curriculum

    def counted(mask, fell=None):
        up, down = env.terrain_moves(fell)
        floor = env.terrain_levels == 0
        moves.add_(torch.stack([mask & up, mask & down & ~floor, mask & down & floor, mask]).sum(dim=1))
        update(mask, fell)

    env._update_terrain_curriculum = counted
    print(f"{env.num_envs} robots from level {a.level} of {env.cfg.terrain.num_levels}")
    obs = env.get_observations()
    for t in range(a.steps):
        with torch.inference_mode():
            obs, *_ = env.step(policy(obs))
        if (t + 1) % 250 == 0:
            lv = env.terrain_levels
            up, down, floor, ends = moves.tolist()
            print(
                f"step {t + 1}: mean level {float(lv.float().mean()):.3f}; robots per level "
                f"{torch.bincount(lv, minlength=3).tolist()}; {ends} episode ends: {up} up, {down} down, "
                f"{floor} demoted on level 0",
                flush=True,
            )


if __name__ == "__main__":
    main()
