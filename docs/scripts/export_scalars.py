"""Save the training scalars of run folders as one ``docs/bench/*_training.json`` (the format that
``bench_curves.py`` draws), so curves stay in the repository while the run folders do not.

    python docs/scripts/export_scalars.py LABEL=RUN_DIR [LABEL=RUN_DIR ...] --card "NVIDIA H100" \\
        --command "tools/device/job_multi.sh, RUNS=..." --out docs/bench/h100_training_ab.json

Every ``--every``-th iteration of every scalar tag the runs logged (``runs.report.scalar_curves``).
"""

import argparse
import datetime
import json
from pathlib import Path

from runs.report import scalar_curves


def run_tags(run_dir: Path) -> list[str]:
    """All scalar tags in the run's TensorBoard event files."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags: set[str] = set()
    for f in run_dir.glob("events.out.tfevents.*"):
        acc = EventAccumulator(str(f), size_guidance={"scalars": 1})
        acc.Reload()
        tags.update(acc.Tags().get("scalars", []))
    return sorted(tags)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", metavar="LABEL=RUN_DIR")
    p.add_argument("--card", required=True, help="the GPU the runs trained on, e.g. 'NVIDIA H100'")
    p.add_argument("--command", required=True, help="how the runs were made")
    p.add_argument("--note", default="")
    p.add_argument("--every", type=int, default=10, help="keep every N-th iteration (default 10)")
    p.add_argument("--out", required=True)
    a = p.parse_args()
    out = {"card": a.card, "date": datetime.date.today().isoformat(), "command": a.command, "note": a.note}
    for spec in a.runs:
        label, sep, path = spec.partition("=")
        run = Path(path)
        if not sep or not run.is_dir():
            p.error(f"{spec!r}: expected LABEL=RUN_DIR with an existing folder")
        curves = {}
        for tag, (steps, values) in scalar_curves(run, run_tags(run)).items():
            keep = [(s, round(v, 6)) for s, v in zip(steps, values, strict=True) if s % a.every == 0 or s == steps[-1]]
            if keep:
                curves[tag] = keep
        out[label] = curves
    Path(a.out).write_text(json.dumps(out) + "\n")
    print(f"wrote {a.out}: {', '.join(k for k in out if isinstance(out[k], dict))}")


if __name__ == "__main__":
    main()
