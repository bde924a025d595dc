"""How much a policy's actions move when only its command inputs change (docs/results.md, session 11).

``--num_envs`` robots at ``--level`` run the deterministic policy under a zero command for ``--steps``
control steps. Every 5th state after ``--warmup`` is fed to the actor twice: as it is, and with the
command inputs of all proprioceptive frames set to (0.5, 0, 0), (0, 0.5, 0) or (0, 0, 0.5) (scaled
as the env scales them). Printed per joint: the actions' std over time and robots, and per command
the mean |change| and mean change, in action units (x ``action_scale`` rad).

    python docs/scripts/command_sensitivity.py logs/s10_teacher_run
"""

import fixed_command

PROBES = {"vx 0.5": (0.5, 0.0, 0.0), "vy 0.5": (0.0, 0.5, 0.0), "yaw 0.5": (0.0, 0.0, 0.5)}


def main() -> None:
    import torch

    from envs.locomotion_env import PROPRIO_DIM, PROPRIO_LAYOUT

    c0, c1 = PROPRIO_LAYOUT["command"]
    p = fixed_command.parser(__doc__, steps=150)
    a = p.parse_args()
    env, policy = fixed_command.load(a, [0.0, 0.0, 0.0])
    scale = torch.tensor(env.cfg.observations.command_scale)
    obs, states = env.get_observations(), []
    for t in range(a.steps):
        with torch.inference_mode():
            obs, _, _, _ = env.step(policy(obs))
        if t >= a.warmup and t % 5 == 0:
            states.append(obs.clone())
    torch.set_printoptions(precision=3, linewidth=150)
    with torch.inference_mode():
        base = [policy(o) for o in states]
        print("action std per joint  ", torch.stack(base).std(dim=(0, 1)))
        for name, cmd in PROBES.items():
            diffs = []
            for o, a0 in zip(states, base, strict=True):
                o2 = o.clone()
                frames = o2["policy"].view(o2["policy"].shape[0], -1, PROPRIO_DIM)
                frames[:, :, c0:c1] = torch.tensor(cmd) * scale
                diffs.append(policy(o2) - a0)
            d = torch.stack(diffs)
            print(f"{name}: mean |da| per joint", d.abs().mean(dim=(0, 1)))
            print(f"{name}: mean da per joint  ", d.mean(dim=(0, 1)))


if __name__ == "__main__":
    main()
