"""Falls by commanded speed, per terrain type (documented in docs/diagnostics.md).

The rollout is evaluate.py's (``evaluate_rollout``'s placement, commands and respawns, the run's
training-time randomization and noise), with the 6 terrain types of ``--split_types``. Each control
step is binned by the speed ``|cmd_xy|`` its robot was commanded; per type and bin it prints the
falls per robot-minute spent in that bin and the robot-minutes themselves. Then, per type, which
way the robots were leaning at the start of the step that fell (the horizontal part of the base's
up axis, in the heading frame), against the commanded direction: toward it (within 45 deg, a fall
forward along the command), away from it, or to the side.

    python docs/scripts/falls_by_command.py resources/teachers/casbot_teacher --levels 0
    python docs/scripts/falls_by_command.py RUN --levels 0 2 4 6 --num_envs 768 --steps 300 \\
        --set env.randomization.restitution_keeps_stiffness=false
"""

from __future__ import annotations

import argparse
import sys

BINS = (0.0, 0.5, 1.0, 1.5, 2.2)
"""Commanded-speed bin edges [m/s]; evaluate.py's commands reach 1.5 * sqrt(2) = 2.12 m/s."""


LEAN = ("toward", "side", "away")
"""Lean of a falling robot against its command: cosine above cos 45 deg, between, below -cos 45 deg
(a zero command, which evaluate.py's commands rarely are, counts as side)."""


def lean_against_command(base_quat, yaw, cmd_xy):
    """Cosine ``(N,)`` between the lean (horizontal part of the base's up axis, turned into the
    heading frame by ``-yaw (N,)``) and the commanded velocity ``cmd_xy (N, 2)`` of the heading frame."""
    import torch

    from envs.mdp.math import quat_rotate

    up = quat_rotate(base_quat, torch.tensor([0.0, 0.0, 1.0], device=base_quat.device).expand(len(base_quat), 3))
    c, s = torch.cos(yaw), torch.sin(yaw)
    lean = torch.stack([c * up[:, 0] + s * up[:, 1], -s * up[:, 0] + c * up[:, 1]], dim=-1)
    return (lean * cmd_xy).sum(-1) / (lean.norm(dim=-1) * cmd_xy.norm(dim=-1)).clamp_min(1e-9)


def falls_by_command(env, policy, steps: int, levels: list[int], command_range: float) -> dict:
    """``{type: {"bins": [(falls, robot-minutes) per BINS bin], "lean": {LEAN name: falls}}}`` of
    evaluate.py's rollout on the 6 split types."""
    import math

    import torch

    from envs.terrain import SPLIT_GROUPS
    from runs.evaluation import eval_placement, evaluate_rollout

    speeds, fell_before, cosines = [], [], []

    def recording(obs):  # the command of the step about to be taken, the lean it starts from, and the last fall
        cmd = env.commands[:, :2].clone()
        speeds.append(cmd.norm(dim=-1))
        cosines.append(lean_against_command(env.base_quat, env.euler[:, 2], cmd))
        fell_before.append(env.terminated.clone())
        return policy(obs)

    _, _, group, names = eval_placement(env, levels, SPLIT_GROUPS)
    evaluate_rollout(env, recording, steps, levels, command_range, SPLIT_GROUPS)
    falls = torch.stack(fell_before[1:] + [env.terminated.clone()])  # (T, N): step t fell
    speed = torch.stack(speeds)  # (T, N): the speed step t was commanded
    b = (torch.bucketize(speed, torch.tensor(BINS, device=speed.device), right=True) - 1).clamp(0, len(BINS) - 2)
    minutes = env.dt / 60.0
    cos = torch.stack(cosines)  # (T, N): lean against command at the start of step t
    edge = math.cos(math.pi / 4)
    lean = {"toward": cos > edge, "side": cos.abs() <= edge, "away": cos < -edge}
    out = {}
    for g, name in enumerate(names):
        m = (group == g).expand_as(b)
        out[name] = {
            "bins": [
                (float(falls[m & (b == k)].sum()), float((m & (b == k)).sum()) * minutes) for k in range(len(BINS) - 1)
            ],
            "lean": {k: float((falls & m & v).sum()) for k, v in lean.items()},
        }
    return out


def main(argv=None) -> int:
    from runs.diagnostics import add_rollout_args, rollout_from_args

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_rollout_args(p)
    loaded = rollout_from_args(p, argv)
    if loaded is None:
        return 2
    a, env, policy = loaded
    table = falls_by_command(env, policy, a.steps, a.levels, a.command_range)
    head = " | ".join(f"{lo:.1f}-{hi:.1f} m/s" for lo, hi in zip(BINS[:-1], BINS[1:], strict=True))
    print(f"{a.run}, levels {a.levels}: falls per robot-minute (robot-minutes) by commanded speed")
    print(f"{'type':12s} | {head} | all")
    for name, row in table.items():
        cells = row["bins"]
        total = (sum(f for f, _ in cells), sum(t for _, t in cells))
        text = [f"{f / t:5.2f} ({t:5.1f})" if t > 0 else "  n/a" for f, t in (*cells, total)]
        print(f"{name:12s} | " + " | ".join(text))
    print("falls by lean against the command at the start of the falling step (toward / side / away)")
    for name, row in table.items():
        print(f"{name:12s} | " + " / ".join(f"{row['lean'][k]:.0f}" for k in LEAN))
    return 0


if __name__ == "__main__":
    sys.exit(main())
