"""How a trained policy responds to fixed velocity commands: the diagnostic behind docs/results.md
(session 8: "the teacher steps in place").

For each command (vx, vy, yaw rate), ``--num_envs`` robots at ``--level`` of the curriculum terrain run
the deterministic policy for ``--steps`` control steps. The first ``--warmup`` steps are skipped, and
the command is held (no resampling). Printed per command: the mean base-frame forward speed and the
mean yaw rate. The spread of the per-robot mean yaw rates and the high-frequency yaw-rate RMS
(deviation from each robot's own mean) are printed too, with the share of that deviation's power
above 5 Hz and the mean |a_t - a_(t-1)| of the policy's actions per control step (chatter: the PD
target moves by ``action_scale`` times that every step).

    python docs/scripts/command_response.py resources/teachers/casbot_teacher
    python docs/scripts/command_response.py RUN --set env.randomization.lag_step_s=0.005   # old lags
"""

import fixed_command

COMMANDS = ([0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, -0.5])


def main() -> None:
    import torch

    p = fixed_command.parser(__doc__, steps=400)
    a = p.parse_args()
    for cmd in COMMANDS:
        env, policy = fixed_command.load(a, cmd)
        obs = env.get_observations()
        wz, vx, acts = [], [], []
        for t in range(a.steps):
            with torch.inference_mode():
                act = policy(obs)
                obs, _, _, _ = env.step(act)
            if t >= a.warmup:
                wz.append(env.base_ang_vel[:, 2].clone())
                vx.append(env.base_lin_vel[:, 0].clone())
                acts.append(act.clone())
        wz, vx, acts = torch.stack(wz), torch.stack(vx), torch.stack(acts)  # (T, N), (T, N), (T, N, 12)
        dev = wz - wz.mean(0)
        hf = float(dev.square().mean().sqrt())
        power = torch.fft.rfft(dev, dim=0).abs().square().mean(1)[1:]  # (T//2,), the mean left out
        freq = torch.fft.rfftfreq(dev.shape[0], d=env.dt)[1:]
        above5 = float(power[freq >= 5.0].sum() / power.sum().clamp(min=1e-12))
        chatter = float((acts[1:] - acts[:-1]).abs().mean())
        print(
            f"cmd {cmd}: vx {float(vx.mean()):+.3f} m/s; yaw rate {float(wz.mean()):+.3f} rad/s "
            f"(per-robot sd {float(wz.mean(0).std()):.3f}, high-freq rms {hf:.3f}, {above5:.2f} of its power "
            f"above 5 Hz); |delta a| per step {chatter:.3f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
