"""How far a policy is from left-right symmetric, under a held command (this CPU).

Rolls the policy out (``fixed_command``: mean actions, ``--num_envs`` robots on ``--level``) and,
after ``--warmup`` steps, also asks it for its action at the mirror image of each observation
(``envs.mdp.symmetry``). A symmetric policy gives there the mirror image of its action. Per joint:
the mean action, the mean of the mirrored action (what the other leg would need for a symmetric
posture), the mean action at the mirrored observations, the RMS gap between the last two, and the
mean joint position. Last line: the mirror loss rsl-rl's symmetry extension would log
(``Loss/symmetry``: MSE over joints and samples) and the actions' mean square.

    python docs/scripts/mirror_gap.py RUN [--task casbot_student] [--command 0.5 0 0]
"""

import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fixed_command  # noqa: E402


def main() -> None:
    p = fixed_command.parser(__doc__, 200)
    p.add_argument("--command", type=float, nargs=3, default=[0.5, 0.0, 0.0], metavar=("VX", "VY", "WZ"))
    a = p.parse_args()
    from envs.mdp import symmetry as S
    from envs.robots import casbot_se as robot

    env, policy = fixed_command.load(a, a.command)
    obs = env.get_observations()
    acts, at_mirror, q = [], [], []
    with torch.no_grad():
        for t in range(a.warmup + a.steps):
            act = policy(obs)
            if t >= a.warmup:
                acts.append(act.clone())
                at_mirror.append(policy(S.mirror_obs(obs)))
                q.append(env.dof_pos - env.default_dof_pos)
            obs, _, _, _ = env.step(act)
    acts, at_mirror, q = (torch.cat(x) for x in (acts, at_mirror, q))
    mirrored = S.mirror_actions(acts)
    gap = at_mirror - mirrored
    print(f"{a.run}: command {a.command}, {a.num_envs} robots, level {a.level}, {a.steps} steps after {a.warmup}")
    print(f"{'joint':18s} {'mean a':>8s} {'mirror(a)':>10s} {'a(mirror o)':>12s} {'RMS gap':>8s} {'q - q0':>8s}")
    for i, name in enumerate(robot.LEG_JOINTS):
        print(
            f"{name:18s} {acts[:, i].mean():8.2f} {mirrored[:, i].mean():10.2f} {at_mirror[:, i].mean():12.2f}"
            f" {gap[:, i].pow(2).mean().sqrt():8.2f} {q[:, i].mean():8.3f}"
        )
    print(f"mirror loss (MSE) {gap.pow(2).mean():.3f}; actions' mean square {acts.pow(2).mean():.3f}")


if __name__ == "__main__":
    main()
