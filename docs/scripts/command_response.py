"""How a trained policy responds to fixed velocity commands: the diagnostic behind docs/results.md
(session 8: "the teacher steps in place").

For each command (vx, vy, yaw rate), ``--num_envs`` robots at ``--level`` of the curriculum terrain run
the deterministic policy for ``--steps`` control steps. The first ``--warmup`` steps are skipped, and
the command is held (no resampling). Printed per command: the mean base-frame forward speed and the
mean yaw rate. The spread of the per-robot mean yaw rates and the high-frequency yaw-rate RMS
(deviation from each robot's own mean) are printed too.

    python docs/scripts/command_response.py resources/teachers/casbot_teacher_h100
    python docs/scripts/command_response.py RUN --set env.randomization.lag_step_s=0.005   # old lags
"""

import argparse
import sys
import types
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

COMMANDS = ([0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, -0.5])


def main() -> None:
    import torch

    import play
    from cfg.overrides import apply_overrides

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", help="run folder or teacher pack")
    p.add_argument("--task", default="casbot_teacher")
    p.add_argument("--num_envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--warmup", type=int, default=50)
    p.add_argument("--level", type=int, default=0)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="env.* items")
    a = p.parse_args()
    for cmd in COMMANDS:
        args = types.SimpleNamespace(
            task=a.task,
            load_run=a.run,
            checkpoint=None,
            log_root="logs",
            device="cpu",
            num_envs=a.num_envs,
            seed=a.seed,
            command=cmd,
            teacher=None,
            terrain="any",
            level=a.level,
        )
        env, runner, _, _ = play.load_run(args, lambda c: apply_overrides({"env": c}, a.overrides))
        play.place(env, args)
        env.cfg.commands.resample_time_s = 1e9  # hold the command
        policy = runner.get_inference_policy(device=env.device)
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
