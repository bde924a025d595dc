"""Print key training scalars of run folders (TensorBoard events, read by ``runs.report.scalar_curves``)
at a few iterations, as a table in the device call's output.

usage: python tools/device/summ.py RUN_DIR [RUN_DIR ...]
"""

import sys
from pathlib import Path

from runs.report import scalar_curves

TAGS = [
    "Train/mean_episode_length",
    "/rew/tracking_lin_vel",
    "/rew/tracking_ang_vel",
    "/rew/contact_pattern",
    "/terrain/level",
    "/commands/lin_vel_range",
    "/commands/forward_range",
    "/commands/yaw_range",
    "/rew/clipped_fraction",
    "/rew/clipped_by_contact_forces",
    "/health/torque_at_limit",
    "/health/foot_force_p50",
    "/health/foot_force_p90",
    "/health/action_rate",
    "/health/speed_ratio",
    "Eval/health/speed_ratio",
    "Eval/health/yaw_ratio",
    "Eval/falls_per_robot",
    "Loss/learning_rate",
    "Policy/mean_std",
    "Perf/collection_time",
    "Perf/learning_time",
    "Loss/action_gap",
    "Loss/disc_acc_student",
]
MARKS = [100, 200, 300, 400, 600, 800, 1000, 1200, 1500, 2000, 2500, 3000]

for run in sys.argv[1:]:
    curves = {t: dict(zip(*c, strict=True)) for t, c in scalar_curves(Path(run), TAGS).items()}
    curves = {t: c for t, c in curves.items() if c}
    if not curves:
        print(run, "no scalars")
        continue
    last = max(max(c) for c in curves.values())
    marks = sorted({m for m in MARKS if m < last} | {last})
    print(f"== {run}: iterations 0-{last}")
    print("tag".ljust(28) + "".join(f"{m:>8}" for m in marks))
    for tag, vals in curves.items():
        print(tag[-28:].ljust(28) + "".join(f"{vals[min(vals, key=lambda x: abs(x - m))]:8.3f}" for m in marks))
