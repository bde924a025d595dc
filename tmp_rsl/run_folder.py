"""A run folder: its record (``config.json``), its checkpoints, and its actor-only pack.

``train.py`` writes a run folder; resume, play, evaluation, the student's teacher lookup and the
packs read it, all through this module:

- ``config.json``, the record: ``{"task", "device", "agent", "env", "obs_dims", "num_actions",
  "overrides", "teacher", "teacher_spec", "world_size", "tf32"}``, written atomically
  (:func:`write_record`), read with one clear error for a missing, unreadable or malformed file
  (:func:`read_record`, :func:`record_task`);
- ``model_<iteration>.pt`` checkpoints (``tmp_rsl.checkpoints``: safe loading, pruning;
  :func:`latest_checkpoint` here);
- :func:`pack_actor`: the record plus an actor-only checkpoint in another folder, a valid run
  folder for ``--teacher``, ``play.py`` and ``evaluate.py`` (``python -m tmp_rsl.run_folder RUN OUT``;
  RUN is a run folder or one of its checkpoint files).

Turning the record's ``env`` section back into config objects is ``cfg.records``'s job.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch

from tmp_rsl.checkpoints import CheckpointError, atomic_torch_save, load_checkpoint, run_checkpoints

RECORD = "config.json"


class RecordError(ValueError):
    """A run record (``config.json``) that is missing, unreadable or not what ``train.py`` writes."""


def record_path(run: str | Path) -> Path:
    """The ``config.json`` of a run folder, or of the folder that holds a checkpoint file."""
    p = Path(run)
    return (p.parent if p.is_file() else p) / RECORD


def read_record(run: str | Path, sections: tuple[str, ...] = ("env",)) -> dict:
    """The record of a run folder (or of a checkpoint's folder) as a dict holding ``sections``
    (each a JSON object), or one ``RecordError`` that names the file and what is wrong."""
    path = record_path(run)
    try:
        record = json.loads(path.read_text())
    except OSError as e:
        raise RecordError(f"{path} cannot be read: {e.strerror or e}") from e
    except ValueError as e:
        raise RecordError(f"{path} is not valid JSON: {e}") from e
    if not isinstance(record, dict):
        raise RecordError(f"{path} is no JSON object (not a run written by train.py?)")
    for s in sections:
        if not isinstance(record.get(s), dict):
            raise RecordError(f"{path} has no {s} section (not a run written by train.py?)")
    return record


def record_task(run: str | Path) -> str | None:
    """The task a run's record names; None where there is no record or it names none (a record
    that is no valid JSON raises ``RecordError``)."""
    path = record_path(run)
    if not path.is_file():
        return None
    record = read_record(run, sections=())
    task = record.get("task")
    return task if isinstance(task, str) else None


def write_record(run_dir: Path, record: dict, previous: dict | None = None) -> None:
    """Write ``record`` as the run's ``config.json`` atomically, unless it equals ``previous``
    (the record read on a resume) already."""
    if previous and json.loads(json.dumps(record, default=str)) == previous:
        return
    tmp = Path(run_dir) / f"{RECORD}.tmp"
    tmp.write_text(json.dumps(record, indent=2, default=str))
    os.replace(tmp, Path(run_dir) / RECORD)


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The ``model_<iteration>.pt`` of ``run_dir`` with the highest iteration, None when it has none
    (other names, such as a ``model_best.pt``, are not checkpoints of the run's own)."""
    ckpts = run_checkpoints(run_dir)
    return ckpts[-1] if ckpts else None


def half_weights(state_dict: dict) -> dict:
    """A network state dict with its floating tensors in float16, except the normalisers'
    statistics (keys with ``normalizer.``: a float16 mean can be off by a large fraction of a small
    std, a float16 count overflows). ``load_state_dict`` casts float16 back into a float32 model."""
    return {
        k: v.half() if torch.is_tensor(v) and v.is_floating_point() and "normalizer." not in k else v
        for k, v in state_dict.items()
    }


def pack_actor(run_dir: Path, out_dir: Path, checkpoint: str | None = None, half: bool = False) -> Path:
    """Copy the record of ``run_dir`` and the actor of its checkpoint ``checkpoint`` (a file name in
    the folder; default: the latest ``model_<iteration>.pt``) into ``out_dir``.

    A packed teacher is a valid ``--teacher`` argument (the student needs only the actor; the
    critic and optimiser state are dropped, ~4x smaller); a packed student plays, evaluates and
    exports without its teacher's checkpoint: a record that names a teacher gets its
    ``teacher_spec`` (actor class and observation groups, read from the teacher's own record where
    the run's lacks it). ``half`` stores the network weights as float16 (half the size again) and
    keeps the observation normaliser's statistics in float32. Returns the written checkpoint path;
    ``RecordError`` / ``CheckpointError`` for what cannot be read.
    """
    run_dir = Path(run_dir)
    if run_dir.is_file():  # a checkpoint file of a run
        run_dir, checkpoint = run_dir.parent, run_dir.name
    if not run_dir.is_dir():
        raise RecordError(f"run {run_dir} not found")
    record = read_record(run_dir, sections=())
    ckpt = run_dir / checkpoint if checkpoint else latest_checkpoint(run_dir)
    if ckpt is None or not ckpt.is_file():
        raise RecordError(f"run {run_dir} has no checkpoint {checkpoint or 'model_<iteration>.pt'}")
    data = load_checkpoint(ckpt, map_location="cpu")
    if not isinstance(data, dict) or "actor_state_dict" not in data:
        raise CheckpointError(f"checkpoint {ckpt} has no actor_state_dict")
    if record.get("teacher") and not record.get("teacher_spec"):
        t_record = Path(record["teacher"]).parent / RECORD  # the teacher's checkpoint itself may be gone
        try:
            agent: Any = read_record(t_record.parent, sections=("agent",))["agent"]
            record["teacher_spec"] = {"actor": agent["actor"], "obs_groups": agent["obs_groups"]["actor"]}
        except RecordError as e:
            raise RecordError(f"student run {run_dir} records no teacher_spec, and {e}") from e
        except (KeyError, TypeError) as e:
            raise RecordError(
                f"student run {run_dir} records no teacher_spec and {t_record} lacks the actor ({e})"
            ) from e
    out_dir.mkdir(parents=True, exist_ok=True)
    actor = data["actor_state_dict"]
    if half:
        actor = half_weights(actor)
    # env_state (terrain levels, command ranges): what the policy trained on, for an export's policy.json
    slim = {"actor_state_dict": actor, "iter": data.get("iter"), "infos": data.get("infos")}
    if data.get("env_state") is not None:
        slim["env_state"] = data["env_state"]
    dst = out_dir / ckpt.name
    atomic_torch_save(slim, dst)
    write_record(out_dir, record)
    return dst


if __name__ == "__main__":
    import argparse
    import sys

    ap = argparse.ArgumentParser(description="pack a run (config.json + actor-only checkpoint)")
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--checkpoint", default=None, help="a model_<it>.pt of the run (default: the latest)")
    ap.add_argument("--half", action="store_true", help="float16 network weights (normaliser stays float32)")
    a = ap.parse_args()
    try:
        print(pack_actor(a.run_dir, a.out_dir, a.checkpoint, a.half))
    except (RecordError, CheckpointError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
