"""Gait health of runs on the nominal robot at terrain level 0 under held forward commands
(``envs.mdp.metrics.held_command_health``), one JSON line per (run, command).

usage: python tools/device/held.py [--device cuda] [--num_envs 64] [--steps 300] RUN [RUN ...] --vx 0.5 1.0 1.5
"""

import argparse
import json

from cfg.overrides import apply_overrides
from envs.mdp.metrics import held_command_health
from runs.loading import load_run, place


def nominal(c) -> None:
    apply_overrides({"env": c}, ["env.randomization.enabled=false", "env.randomization.push_robots=false"])


p = argparse.ArgumentParser()
p.add_argument("runs", nargs="+")
p.add_argument("--vx", type=float, nargs="+", default=[0.5, 1.0, 1.5])
p.add_argument("--device", default=None)
p.add_argument("--num_envs", type=int, default=64)
p.add_argument("--steps", type=int, default=300)
p.add_argument("--set", action="append", default=[], help="env.KEY=VALUE for every run")
a = p.parse_args()
for run in a.runs:
    for vx in a.vx:
        env, runner, ckpt, _ = load_run(
            "casbot_teacher",
            run,
            device=a.device,
            num_envs=a.num_envs,
            seed=1,
            hold_command=True,
            sets=a.set,
            env_overrides=nominal,
        )
        place(env, level=0, command=(vx, 0.0, 0.0))
        out = held_command_health(env, runner.get_inference_policy(device=env.device), (vx, 0.0, 0.0), a.steps)
        print(json.dumps({"run": str(run), "ckpt": ckpt.name, "vx": vx, **{k: round(v, 4) for k, v in out.items()}}))
