"""Where a policy's reward goes, step by step: the per-term budget and the clipped steps.

Under ``rewards.only_positive`` (the default) a step whose weighted terms sum below zero pays 0,
so in those steps no change of gait or speed changes the return. This script rolls out the
deterministic policy of a run at fixed commands and prints, from the per-step weighted terms:

- each term's mean per second of episode (weights and the control dt included, as the
  ``/rew/*`` scalars in TensorBoard),
- the share of steps clipped to 0, and the mean of each term over the clipped steps, and the share
  the contact-force term alone clips (the other terms sum to >= 0),
- the per-foot touch force of feet in contact (mean, 90th and 99th percentile, maximum), and in single support
  the share of steps whose stance-foot force exceeds the contact-force threshold,
- the clipped share and the paid reward per second the same steps would have under other
  contact-force thresholds (``--thresholds``), recomputed from the recorded foot forces.

    python docs/scripts/reward_budget.py resources/teachers/casbot_teacher
    python docs/scripts/reward_budget.py RUN --forward 1.0   # one forward command (vy = yaw = 0) instead

Per command it also prints the reward the steps paid (each step's sum clipped at zero under
``only_positive``), per second: what PPO maximises, so two policies compare on it under one reward.

Steps in which a world resets are left out (the state after the step is the reset state).
"""

import types

from runs.diagnostics import add_held_commands, held_commands, held_parser, load_held

COMMANDS = ([0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.3, 0.3, 0.0], [0.0, 0.0, 0.5])


def paid_per_s(env, total) -> float:
    """Mean reward paid per second for per-step sums ``total (M,)``: clipped at 0 under ``only_positive``."""
    paid = total.clamp(min=0) if env.cfg.rewards.only_positive else total
    return float(paid.mean() / env.dt)


def main() -> None:
    import torch

    p = held_parser(__doc__, steps=250)
    p.add_argument("--thresholds", type=float, nargs="*", default=[400.0, 500.0, 600.0, 700.0])
    add_held_commands(p)
    a = p.parse_args()
    for cmd in held_commands(a, COMMANDS):
        env, policy = load_held(a, cmd)
        names = env.active_reward_names
        scale = env.dt if env.cfg.rewards.scale_by_dt else 1.0
        cf = env.reward_terms["contact_forces"] if "contact_forces" in names else None
        rows, forces, contact = [], [], []
        obs = env.get_observations()
        for t in range(a.steps):
            with torch.inference_mode():
                obs, _, dones, _ = env.step(policy(obs))
                if t < a.warmup:
                    continue
                r = env.reward_breakdown()  # (K, N) weighted per-step terms
                keep = ~dones.bool()
                rows.append(r[:, keep])
                forces.append(env.foot_forces[keep].clone())
                contact.append(env.foot_contact[keep].clone())
        r = torch.cat(rows, dim=1)  # (K, M) weighted per-step terms
        f = torch.cat(forces)  # (M, 2)
        c = torch.cat(contact).bool()
        total = r.sum(0)
        clipped = total < 0
        per_s = r.mean(1) / env.dt
        print(
            f"cmd {cmd}: {r.shape[1]} world-steps, clipped {float(clipped.float().mean()):.3f}, "
            f"paid {paid_per_s(env, total):+.3f} /s (unclipped sum {float(per_s.sum()):+.3f} /s)"
        )
        for i, k in enumerate(names):
            cl = float(r[i, clipped].mean() / env.dt) if clipped.any() else float("nan")
            print(f"  {k:20s} {float(per_s[i]):+8.3f} /s   in clipped steps {cl:+8.3f} /s")
        fc = f[c]
        if fc.numel():
            q = fc.quantile(torch.tensor([0.9, 0.99]))
            print(
                f"  foot force in contact: mean {float(fc.mean()):.0f} N, p90 {float(q[0]):.0f} N, "
                f"p99 {float(q[1]):.0f} N, max {float(fc.max()):.0f} N"
            )
        single = c.sum(-1) == 1
        if single.any() and cf is not None:
            fs = (f * c)[single].sum(-1)
            th = cf.params.get("threshold", 400.0)
            print(
                f"  single support {float(single.float().mean()):.2f} of steps: stance-foot force mean "
                f"{float(fs.mean()):.0f} N, above {th:.0f} N in {float((fs > th).float().mean()):.2f}"
            )
        if cf is not None:
            i = names.index("contact_forces")
            rest = total - r[i]
            alone = float((clipped & (rest >= 0)).float().mean())
            print(f"  clipped by the contact-force term alone (rest >= 0): {alone:.3f}")
            for th in a.thresholds:
                recorded = types.SimpleNamespace(foot_forces=f)  # the term itself, at another threshold
                pen = cf.func(recorded, **{**cf.params, "threshold": th}) * cf.weight * scale
                tot = rest + pen
                print(
                    f"  contact threshold {th:5.0f} N: clipped {float((tot < 0).float().mean()):.3f}, "
                    f"paid {paid_per_s(env, tot):+.3f} /s"
                )
        print(end="", flush=True)


if __name__ == "__main__":
    main()
