"""What the reward table pays a scripted gait: standing still against marching in place open loop.

No policy is trained or loaded. The robots (default teacher config, randomization and lags on,
level 0) get a zero velocity command and, each control step, one of two scripted actions:

- ``stand``: a = 0, PD targets at the default pose;
- ``march A``: the reference gait of ``ref_joint_pos`` with amplitude A [rad], played open loop
  (PD targets at ``rewards.ref_joint_targets``: each leg folds as its swing-height reference rises).

For each it prints every active reward term's mean per second (the ``/rew/*`` scale), the clipped
share of steps (``only_positive``), the falls per robot-minute, the single-support share and the
mean foot apex over the ground. If marching earns less than standing in the terms a stepping
policy must pass through, the table itself favours standing, whatever the optimiser does.

    python docs/scripts/scripted_gait.py --amplitudes 0.15 0.25 0.33 --steps 400
    python docs/scripts/scripted_gait.py --set env.rewards.ref_joint_pos.weight=1.6
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def main() -> None:
    import torch

    from cfg import get_task
    from cfg.overrides import apply_overrides
    from envs.locomotion_env import CasbotLocomotionEnv
    from envs.mdp import rewards as R

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="casbot_teacher")
    p.add_argument("--num_envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--warmup", type=int, default=50)
    p.add_argument("--amplitudes", type=float, nargs="*", default=[0.15, 0.25, 0.33])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="env.* items")
    a = p.parse_args()
    torch.manual_seed(a.seed)
    cfg = get_task(a.task).env_cfg()
    cfg.num_envs = a.num_envs
    cfg.terrain.num_levels = 2
    apply_overrides({"env": cfg}, a.overrides)
    cfg.commands.resample_time_s = 1e9
    cfg.commands.curriculum = False
    env = CasbotLocomotionEnv(cfg, "cpu")
    zero = torch.zeros(env.num_envs, 3)
    for name, amp in [("stand", 0.0)] + [(f"march {x:.2f}", x) for x in a.amplitudes]:
        env.place_envs(torch.zeros_like(env.terrain_levels), env.terrain_cols)
        env.commands[:] = zero
        rows, contact, apex = [], [], []
        falls = torch.zeros((), dtype=torch.long)
        for t in range(a.steps):
            # this step's reference targets as actions (q* = q0 + action_scale * a)
            act = (R.ref_joint_targets(env, amp) - env.default_dof_pos) / env.cfg.control.action_scale
            with torch.inference_mode():
                _, _, dones, extras = env.step(act)
                env.commands[:] = zero
                if t < a.warmup:
                    continue
                keep = ~dones.bool()
                falls += (dones.bool() & ~extras["time_outs"].bool()).sum()
                rows.append(env.reward_breakdown()[:, keep])
                contact.append(env.foot_contact[keep].clone())
                apex.append(env.foot_height[keep].clone())
        r = torch.cat(rows, dim=1)
        c = torch.cat(contact).bool()
        total = r.sum(0)
        minutes = a.num_envs * (a.steps - a.warmup) * env.dt / 60
        single = float((c.sum(-1) == 1).float().mean())
        print(
            f"{name}: {r.shape[1]} world-steps, total {float(total.mean() / env.dt):+.3f} /s, "
            f"clipped {float((total < 0).float().mean()):.3f}, falls {int(falls) / minutes:.2f} per robot-minute, "
            f"single support {single:.2f}"
        )
        h = torch.cat(apex)
        if h.numel():
            print(f"  foot height over ground: mean {float(h.mean()):.3f} m, p95 {float(h.quantile(0.95)):.3f} m")
        for i, k in enumerate(env.active_reward_names):
            print(f"  {k:20s} {float(r[i].mean() / env.dt):+8.3f} /s")
        print(end="", flush=True)


if __name__ == "__main__":
    main()
