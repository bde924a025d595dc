"""Print key training scalars of run folders (TensorBoard events) at a few iterations.
usage: python summ.py RUN_DIR [RUN_DIR ...]"""

import glob
import sys

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

TAGS = [
    "Train/mean_episode_length",
    "/rew/tracking_lin_vel",
    "/rew/tracking_ang_vel",
    "/rew/contact_pattern",
    "/rew/ref_joint_pos",
    "/rew/default_joint_pos",
    "/terrain/level",
    "/rew/clipped_fraction",
    "Policy/mean_std",
    "Perf/collection_time",
    "Perf/learning_time",
]


def scalars(run: str) -> dict:
    out = {}
    for f in sorted(glob.glob(f"{run}/events.out.tfevents.*")):
        acc = EventAccumulator(f, size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            out.setdefault(tag, {}).update({e.step: e.value for e in acc.Scalars(tag)})
    return out


for run in sys.argv[1:]:
    s = scalars(run)
    steps = sorted(s.get("Train/mean_episode_length", {}))
    if not steps:
        print(run, "no scalars")
        continue
    last = steps[-1]
    marks = sorted({m for m in [100, 200, 300, 400, 600, 800, 1000, 1200, 1500, 2000, 2500, 3000] if m < last} | {last})
    print(f"== {run}: iterations 0-{last}")
    print("tag".ljust(28) + "".join(f"{m:>8}" for m in marks))
    for tag in TAGS:
        if tag not in s:
            continue
        vals = s[tag]
        row = []
        for m in marks:
            k = min(vals, key=lambda x: abs(x - m))
            row.append(f"{vals[k]:8.3f}")
        print(tag[-28:].ljust(28) + "".join(row))
