"""What an evaluation writes and reads back: training curves, aggregation over runs, table, plots.

- ``scalar_curve`` / ``scalar_curves`` / ``terrain_level_curve``: TensorBoard scalars of a run over
  all its event files (Fig. 4 reads ``/terrain/level``); ``write_training_curves`` plots the main training curves;
- ``aggregate``: per method, mean +- std over its runs of the final terrain level and of each
  metric per terrain type; ``write_table`` (``table.md``: methods side by side and the change of
  TMP relative to TS and ROA in %) and ``write_plots`` (``terrain_level.png``, ``tracking_error.png``,
  ``cot.png``);
- ``load_results``: earlier ``results.json`` files merged by method (``evaluate.py --from_results``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from runs import RunError

METHOD_ORDER = ("tmp", "ts", "roa", "baseline", "oracle", "teacher", "ts_teacher")
"""Column order of ``table.md`` and the plots; other methods follow."""
METRICS = ("tracking_error", "cot")
PER_ROBOT = ("falls_per_robot", "faults_per_robot")
"""Counts per robot over the rollout, aggregated beside ``METRICS``: falls, and physics faults."""
TABLE_ROWS = (
    ("tracking_error", "tracking error [m/s]"),
    ("cot", "cost of transport"),
    ("falls_per_robot", "falls per robot"),
)
"""``table.md`` rows per terrain type: the paper's two metrics, then the falls per robot in the rollout."""
ROLLOUT_SETTING = ("num_envs", "steps", "levels", "command_range", "overrides", "split_types")
"""A run record's rollout setting: ``--from_results`` merges only records that share it (and ``--seed``)."""


def load_results(paths: list[str]) -> tuple[dict[str, list[dict]], int]:
    """``results.json`` files -> ``({method: [run record]}, seed)``, merged in the order given (the
    seed of the first file: rollouts of different seeds are refused).

    Raises ``RunError`` for a missing or unreadable file, and for rollouts made under different
    settings (``ROLLOUT_SETTING``, the seed, the terrain types), whose numbers share no table."""
    merged: dict[str, list[dict]] = {}
    settings: dict[tuple, str] = {}
    seeds = []
    for name in paths:
        f = Path(name)
        try:
            data = json.loads(f.read_text())
            runs, seed = data["runs"], data["args"]["seed"]
            seeds.append(seed)
            if not isinstance(runs, dict) or not all(isinstance(v, list) for v in runs.values()):
                raise TypeError("'runs' is not {method: [run, ...]}")
            for method, recs in runs.items():
                for r in recs:
                    missing = [k for k in ("final_level", "curve_it", "curve_level") if k not in r]
                    if missing:
                        raise KeyError(f"run record of {method!r} lacks {missing}")
                    if "terrain" in r:
                        key = (seed, *(json.dumps(r.get(k)) for k in ROLLOUT_SETTING), tuple(r["terrain"]))
                        settings.setdefault(key, f"{f}: {method} {r.get('run')}")
                    merged.setdefault(method, []).append(r)
        except FileNotFoundError as e:
            raise RunError(f"--from_results {name}: no such file") from e
        except (OSError, json.JSONDecodeError, KeyError, TypeError) as e:
            raise RunError(f"--from_results {name}: not an evaluate.py results.json ({type(e).__name__}: {e})") from e
    if len(settings) > 1:
        a, b = list(settings.values())[:2]
        raise RunError(
            f"--from_results: rollouts under different settings ({', '.join(ROLLOUT_SETTING)}, seed or "
            f"terrain types) cannot share one table: {a} vs {b}"
        )
    if not merged:
        raise RunError("--from_results: the files hold no runs")
    return merged, seeds[0]


# ---------------------------------------------------------------------- training curves
def scalar_curve(run_dir: Path, tag: str) -> tuple[list[int], list[float]]:
    """``(iterations, values)`` of a TensorBoard scalar over all event files of a run (empty if absent).

    A resumed run writes a new event file; later files win where iterations repeat.
    """
    return scalar_curves(run_dir, [tag])[tag]


def scalar_curves(run_dir: Path, tags: list[str]) -> dict[str, tuple[list[int], list[float]]]:
    """:func:`scalar_curve` of each tag, reading every event file once (a file takes seconds to parse)."""
    return merge_curves(scalar_points_by_file(run_dir, tags), tags)


def scalar_points_by_file(run_dir: Path, tags: list[str]) -> list[dict[str, dict[int, float]]]:
    """``[{tag: {iteration: value}}]``, one entry per event file of ``run_dir`` (one per process),
    oldest first; a tag a file lacks maps to ``{}``."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = []
    for f in sorted(run_dir.glob("events.out.tfevents.*"), key=lambda p: p.stat().st_mtime):
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        have = set(acc.Tags().get("scalars", []))
        files.append({t: {e.step: float(e.value) for e in acc.Scalars(t)} if t in have else {} for t in tags})
    return files


def merge_curves(files: list[dict[str, dict[int, float]]], tags: list[str]) -> dict[str, tuple[list[int], list[float]]]:
    """The files of :func:`scalar_points_by_file` as one curve per tag; later files win where iterations repeat."""
    points: dict[str, dict[int, float]] = {t: {} for t in tags}
    for f in files:
        for t in tags:
            points[t].update(f[t])
    return {t: (sorted(p), [p[k] for k in sorted(p)]) for t, p in points.items()}


def terrain_level_curve(run_dir: Path, tag: str = "/terrain/level") -> tuple[list[int], list[float]]:
    """``(iterations, mean terrain level of all agents)`` from a run's TensorBoard events."""
    return scalar_curve(run_dir, tag)


TRAINING_CURVES = (
    ("/terrain/level", "mean terrain level"),
    ("Train/mean_episode_length", "mean episode length [steps]"),
    ("/rew/tracking_lin_vel", "tracking_lin_vel reward [1/s]"),
    ("Train/mean_reward", "mean episode return"),
)


def write_training_curves(runs: list[tuple[str, Path]], path: Path) -> Path:
    """2x2 PNG of the main training curves of every ``(label, run_dir)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    curves = [(name, scalar_curves(run_dir, [t for t, _ in TRAINING_CURVES])) for name, run_dir in runs]
    for ax, (tag, label) in zip(axes.flat, TRAINING_CURVES, strict=True):
        for name, by_tag in curves:
            it, v = by_tag[tag]
            if it:
                ax.plot(it, v, label=name)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def final_level(values: list[float], frac: float = 0.1) -> float:
    """Mean of the last ``frac`` of a curve (at least one point)."""
    if not values:
        return float("nan")
    k = max(1, int(round(len(values) * frac)))
    return sum(values[-k:]) / k


# ---------------------------------------------------------------------- aggregation and output
def mean_std(xs: list[float]) -> tuple[float, float]:
    """Mean and (population) standard deviation of the values that are not ``nan``."""
    xs = [x for x in xs if not math.isnan(x)]
    if not xs:
        return float("nan"), float("nan")
    m = sum(xs) / len(xs)
    return m, math.sqrt(sum((x - m) ** 2 for x in xs) / len(xs))


def relative_change(a: float, b: float) -> float:
    """``(a - b) / b`` in % (``nan`` when undefined)."""
    if math.isnan(a) or math.isnan(b) or b == 0:
        return float("nan")
    return 100.0 * (a - b) / abs(b)


def aggregate(results: dict[str, list[dict]]) -> dict:
    """Per method: mean/std over runs of the final terrain level and of each metric per terrain type."""
    agg = {}
    for method, runs in results.items():
        entry = {"runs": len(runs), "final_level": mean_std([r["final_level"] for r in runs])}
        rolled = [r for r in runs if "terrain" in r]
        if rolled:
            for g in rolled[0]["terrain"]:
                entry[g] = {k: mean_std([r["terrain"][g][k] for r in rolled]) for k in (*METRICS, *PER_ROBOT)}
        agg[method] = entry
    return agg


def format_mean_std(ms: tuple[float, float], digits: int = 3) -> str:
    """``(mean, std)`` as ``"m ± s"`` (``n/a`` for a ``nan`` mean)."""
    m, s = ms
    return "n/a" if math.isnan(m) else f"{m:.{digits}f} ± {s:.{digits}f}"


def format_pct(x: float) -> str:
    """A relative change in % with its sign (``n/a`` for ``nan``)."""
    return "n/a" if math.isnan(x) else f"{x:+.1f}"


def write_table(agg: dict, path: Path) -> str:
    """``table.md`` of an ``aggregate``: one column per method, TMP against TS and ROA in %; returns the text."""
    methods = [m for m in METHOD_ORDER if m in agg] + [m for m in agg if m not in METHOD_ORDER]
    refs = [r for r in ("ts", "roa") if r in agg and "tmp" in agg]
    head = "| metric | terrain | " + " | ".join(methods) + "".join(f" | TMP vs {r.upper()} (%)" for r in refs) + " |"
    lines = [head, "|" + "---|" * (2 + len(methods) + len(refs))]
    row = ["final terrain level", "all"] + [format_mean_std(agg[m]["final_level"], 2) for m in methods]
    row += [format_pct(relative_change(agg["tmp"]["final_level"][0], agg[r]["final_level"][0])) for r in refs]
    lines.append("| " + " | ".join(row) + " |")
    groups = [g for g in agg[methods[0]] if isinstance(agg[methods[0]][g], dict)]
    for metric, label in TABLE_ROWS:
        for g in groups:
            row = [label, g] + [format_mean_std(agg[m][g][metric]) if g in agg[m] else "n/a" for m in methods]
            row += [format_pct(relative_change(agg["tmp"][g][metric][0], agg[r][g][metric][0])) for r in refs]
            lines.append("| " + " | ".join(row) + " |")
    text = "\n".join(lines) + "\n"
    path.write_text(text)
    return text


def write_plots(results: dict[str, list[dict]], agg: dict, out: Path) -> list[Path]:
    """``terrain_level.png`` (mean +- std over each method's runs) and, after rollouts, the bars of
    ``tracking_error.png`` and ``cot.png`` per terrain type; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    methods = [m for m in METHOD_ORDER if m in agg] + [m for m in agg if m not in METHOD_ORDER]
    written = []
    fig, ax = plt.subplots(figsize=(7, 4))
    for m in methods:
        curves = [(r["curve_it"], r["curve_level"]) for r in results[m] if r["curve_it"]]
        if not curves:
            continue
        n = min(len(c[0]) for c in curves)
        it = np.asarray(curves[0][0][:n])
        v = np.asarray([c[1][:n] for c in curves])
        mu, sd = v.mean(0), v.std(0)
        ax.plot(it, mu, label=f"{m} ({len(curves)} run{'s' if len(curves) > 1 else ''})")
        ax.fill_between(it, mu - sd, mu + sd, alpha=0.2)
    ax.set_xlabel("iteration")
    ax.set_ylabel("mean terrain level")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    written.append(out / "terrain_level.png")
    fig.savefig(written[-1], dpi=120)
    plt.close(fig)

    groups = [g for g in agg[methods[0]] if isinstance(agg[methods[0]][g], dict)]
    if groups:
        for metric, label in (("tracking_error", "tracking error [m/s]"), ("cot", "cost of transport")):
            fig, ax = plt.subplots(figsize=(7, 4))
            width = 0.8 / len(methods)
            x = np.arange(len(groups))
            for i, m in enumerate(methods):
                mu = [agg[m][g][metric][0] if g in agg[m] else np.nan for g in groups]
                sd = [agg[m][g][metric][1] if g in agg[m] else 0.0 for g in groups]
                ax.bar(x + (i - (len(methods) - 1) / 2) * width, mu, width, yerr=sd, capsize=3, label=m)
            ax.set_xticks(x, groups)
            ax.set_ylabel(label)
            ax.legend()
            ax.grid(axis="y", alpha=0.3)
            fig.tight_layout()
            written.append(out / f"{metric}.png")
            fig.savefig(written[-1], dpi=120)
            plt.close(fig)
    return written


def write_report(results: dict[str, list[dict]], agg: dict, out: Path) -> None:
    """``table.md`` (printed) and the PNGs of ``write_plots`` into ``out``."""
    print(write_table(agg, out / "table.md"))
    for p in write_plots(results, agg, out):
        print(f"wrote {p}")


def write_results(out: Path, args: dict, results: dict[str, list[dict]], agg: dict) -> Path:
    """``results.json``: the command's arguments, every run's record by method and their aggregate."""
    path = out / "results.json"
    path.write_text(json.dumps({"args": args, "runs": results, "aggregate": agg}, indent=2))
    return path
