"""How a trained policy responds to fixed velocity commands: the diagnostic behind docs/results.md
(session 8: "the teacher steps in place").

For each command (vx, vy, yaw rate), ``--num_envs`` robots at ``--level`` of the curriculum terrain run
the deterministic policy for ``--steps`` control steps. The first ``--warmup`` steps are skipped, and
the command is held (no resampling). Printed per command: the mean base-frame forward speed and the
mean yaw rate. The spread of the per-robot mean yaw rates and the high-frequency yaw-rate RMS
(deviation from each robot's own mean) are printed too.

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
        wz, vx = [], []
        for t in range(a.steps):
            with torch.inference_mode():
                obs, _, _, _ = env.step(policy(obs))
            if t >= a.warmup:
                wz.append(env.base_ang_vel[:, 2].clone())
                vx.append(env.base_lin_vel[:, 0].clone())
        wz, vx = torch.stack(wz), torch.stack(vx)
        hf = float((wz - wz.mean(0)).square().mean().sqrt())
        print(
            f"cmd {cmd}: vx {float(vx.mean()):+.3f} m/s; yaw rate {float(wz.mean()):+.3f} rad/s "
            f"(per-robot sd {float(wz.mean(0).std()):.3f}, high-freq rms {hf:.3f})",
            flush=True,
        )


if __name__ == "__main__":
    main()
