"""How long a run took to reach the walker's training bars: iterations and seconds of iteration time.

Reads a run folder's TensorBoard events (all its event files; a resumed run's later files win
where iterations repeat) and prints, for each bar, the first iteration at which the scalar reached
it (or the best value and where, when it never did) and the iteration time up to and including
that iteration: the sum of ``Perf/collection_time`` and ``Perf/learning_time`` (a logged value
stands for every iteration since the previous logged one). The first iteration of each event
file (each process) can also hold Warp's JIT and the CUDA-graph capture; their sum is printed
beside, so the time of a run resumed on fresh machines reads with or without those starts.

Bars (issue "a teacher that walks where it is told"): forward command range >= 1.0 m/s and mean
terrain level >= 8, within 3000 iterations.

    python docs/scripts/time_to_bars.py logs/casbot_teacher/RUN
    python docs/scripts/time_to_bars.py RUN --bar /commands/forward_range=1.2 --within 2000
    python docs/scripts/time_to_bars.py RUN --solo_s_per_it 0.68   # a run that shared its card

A run that trained beside others on one card took longer per iteration than it would alone:
``--solo_s_per_it S`` (one iteration's time alone on that card, e.g. ``bench.py --iterations`` in
the same call) adds each bar's iterations times S, the wall-clock time of a fresh run alone.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from runs.report import merge_curves, scalar_points_by_file

PERF = ("Perf/collection_time", "Perf/learning_time")
BARS = ("/commands/forward_range=1.0", "/terrain/level=8")


def iteration_seconds(curves: dict[str, tuple[list[int], list[float]]]) -> dict[int, float]:
    """``{iteration: seconds}`` from the two ``Perf`` curves: each logged iteration's collection plus
    learning time, times the iterations since the previous logged one (1 when every one is logged)."""
    coll = dict(zip(*curves[PERF[0]], strict=True))
    learn = dict(zip(*curves[PERF[1]], strict=True))
    out, prev = {}, None
    for it in sorted(coll.keys() & learn.keys()):
        span = 1 if prev is None else it - prev
        out[it] = (coll[it] + learn[it]) * span
        prev = it
    return out


def report(run_dir: Path, bars: list[tuple[str, float]], within: int, solo_s_per_it: float | None = None) -> list[str]:
    """The lines :func:`main` prints for ``run_dir`` and ``bars`` (``[(tag, threshold)]``);
    ``solo_s_per_it``: also each bar's iterations (counted from 0) times that many seconds."""

    def solo(it: int) -> str:
        return "" if solo_s_per_it is None else f"; alone at {solo_s_per_it:g} s/it: {(it + 1) * solo_s_per_it:.0f} s"

    tags = [*PERF, *(t for t, _ in bars)]
    files = scalar_points_by_file(run_dir, tags)  # each event file read once
    curves = merge_curves(files, tags)
    secs = iteration_seconds(curves)
    if not secs:
        return [f"{run_dir}: no {PERF[0]} / {PERF[1]} scalars"]
    its = sorted(secs)
    # the first iteration each process logged (two files may start at one iteration)
    starts = sorted({min(f[PERF[0]]) for f in files if f[PERF[0]]} & secs.keys())

    def upto(it: int) -> tuple[float, float]:
        """Iteration time to ``it`` and the part of it in event files' first iterations."""
        total = sum(v for k, v in secs.items() if k <= it)
        return total, sum(secs[s] for s in starts if s <= it)

    total, first = upto(its[-1])
    lines = [
        f"{run_dir}: iterations {its[0]}-{its[-1]}, {total:.0f} s of iteration time "
        f"({first:.0f} s of it in the first iterations of its {len(starts)} event file(s), "
        "where a new process compiles)"
    ]
    for tag, bar in bars:
        steps, values = curves[tag]
        if not steps:
            lines.append(f"  {tag} >= {bar:g}: not logged")
            continue
        hit = next((s for s, v in zip(steps, values, strict=True) if v >= bar), None)
        if hit is None:
            best = max(range(len(values)), key=values.__getitem__)
            t, f = upto(steps[best])
            lines.append(
                f"  {tag} >= {bar:g}: not reached; best {values[best]:.3f} at iteration {steps[best]} "
                f"({t:.0f} s, {t - f:.0f} s without the first iterations{solo(steps[best])})"
            )
        else:
            t, f = upto(hit)
            verdict = "within" if hit <= within else "after"
            lines.append(
                f"  {tag} >= {bar:g}: at iteration {hit} ({verdict} {within}), {t:.0f} s "
                f"({t - f:.0f} s without the first iterations{solo(hit)})"
            )
    return lines


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="run folders")
    ap.add_argument("--bar", action="append", default=None, metavar="TAG=VALUE", help=f"default: {' '.join(BARS)}")
    ap.add_argument("--within", type=int, default=3000, help="iterations the bars allow")
    ap.add_argument("--solo_s_per_it", type=float, default=None, help="one iteration alone on the card [s]")
    a = ap.parse_args(argv)
    bars = []
    for item in a.bar or BARS:
        tag, _, value = item.rpartition("=")
        try:
            bars.append((tag, float(value)))
        except ValueError:
            ap.error(f"--bar {item!r}: expected TAG=NUMBER")
        if not tag:
            ap.error(f"--bar {item!r}: expected TAG=NUMBER")
    for run in a.runs:
        if not Path(run).is_dir():
            ap.error(f"{run}: no such run folder")
        print("\n".join(report(Path(run), bars, a.within, a.solo_s_per_it)))


if __name__ == "__main__":
    main()
