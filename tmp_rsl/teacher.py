"""Find, validate and load a teacher run for the student phase.

A run folder (as written by ``train.py``) holds ``config.json`` (``{"agent": ..., "env": ...,
"obs_dims": {group: dim}, "num_actions": A}``) and ``model_<it>.pt`` checkpoints. Every problem
raises :class:`TeacherError` with one line that names what is wrong.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch
from rsl_rl.utils import resolve_class, resolve_obs_groups

from tmp_rsl.checkpoints import CheckpointError, atomic_torch_save, load_checkpoint, run_checkpoints


class TeacherError(ValueError):
    """A teacher run or checkpoint that cannot be used."""


def latest_checkpoint(run_dir: Path) -> Path:
    """The ``model_<iteration>.pt`` of ``run_dir`` with the highest iteration (other names, such as
    a ``model_best.pt``, are not checkpoints of the run's own)."""
    ckpts = run_checkpoints(run_dir)
    if not ckpts:
        raise TeacherError(f"teacher run {run_dir} has no checkpoint (model_<iteration>.pt)")
    return ckpts[-1]


def resolve_teacher(spec: str, log_root: Path, checkpoint: str | None = None) -> tuple[Path, Path]:
    """``spec`` is a run name under ``log_root``, a run folder, or a checkpoint file.

    Returns ``(run_dir, checkpoint_path)``.
    """
    p = Path(spec)
    if p.is_file():
        run_dir, ckpt = p.parent, p
    else:
        run_dir = p if p.is_dir() else log_root / spec
        if not run_dir.is_dir():
            raise TeacherError(f"teacher run {spec!r} not found (looked for a folder {p} and {log_root / spec})")
        if checkpoint is not None:
            ckpt = run_dir / checkpoint
            if not ckpt.is_file():
                raise TeacherError(f"teacher checkpoint {ckpt} not found")
        else:
            ckpt = latest_checkpoint(run_dir)
    if not (run_dir / "config.json").is_file():
        raise TeacherError(f"teacher run {run_dir} has no config.json (not written by train.py?)")
    return run_dir, ckpt


def load_teacher_spec(run_dir: Path, ckpt: Path, obs_dims: dict[str, int], num_actions: int) -> dict:
    """Teacher actor cfg + state dict, checked against the env's observation and action dims.

    Returns the dict ``TMPStudent.construct_algorithm`` expects in ``cfg["teacher"]``.
    """
    try:
        cfg = json.loads((run_dir / "config.json").read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise TeacherError(f"teacher config {run_dir / 'config.json'} unreadable: {e}") from e
    agent = cfg.get("agent", {})
    groups = agent.get("obs_groups", {}).get("actor")
    actor_cfg = agent.get("actor")
    if not groups or not actor_cfg:
        raise TeacherError(f"teacher config {run_dir / 'config.json'} lacks agent.actor / agent.obs_groups.actor")
    if cfg.get("num_actions") != num_actions:
        raise TeacherError(f"teacher acts in {cfg.get('num_actions')} dims, the env has {num_actions} actions")
    saved_dims = cfg.get("obs_dims", {})
    for g in groups:
        if g not in obs_dims:
            raise TeacherError(f"teacher observation group {g!r} is not provided by the env ({sorted(obs_dims)})")
        if saved_dims.get(g) != obs_dims[g]:
            raise TeacherError(f"teacher group {g!r} has dim {saved_dims.get(g)}, the env gives {obs_dims[g]}")
    try:
        data = load_checkpoint(ckpt, map_location="cpu")
    except CheckpointError as e:  # corrupt, truncated, or more than tensors and plain data
        raise TeacherError(f"teacher {e}") from e
    if not isinstance(data, dict) or "actor_state_dict" not in data:
        raise TeacherError(f"teacher checkpoint {ckpt} has no actor_state_dict")
    return {"actor": actor_cfg, "obs_groups": list(groups), "state_dict": data["actor_state_dict"], "path": str(ckpt)}


def build_teacher(obs, cfg: dict, sets: list[str], num_actions: int, device: str, who: str):
    """The frozen teacher of a student algorithm from ``cfg["teacher"]`` (a ``load_teacher_spec`` dict).

    Adds the teacher's groups to ``cfg["obs_groups"]`` and resolves it for ``sets + ["teacher"]``
    (in place, as rsl-rl's ``construct_algorithm`` does), then builds the teacher model and loads
    ``cfg["teacher"]["state_dict"]``; a spec without one (a rollout of a packed student, whose
    teacher acts only in training) keeps the initial weights.
    """
    tcfg = cfg.get("teacher")
    if not tcfg:
        raise ValueError(f"{who} needs cfg['teacher'] (a teacher run); see tmp_rsl.teacher.load_teacher_spec")
    cfg["obs_groups"]["teacher"] = list(tcfg["obs_groups"])
    cfg["obs_groups"] = resolve_obs_groups(obs, cfg["obs_groups"], [*sets, "teacher"])
    t_class, t_cfg = resolve_class(tcfg["actor"])
    teacher = t_class(obs, cfg["obs_groups"], "teacher", num_actions, **t_cfg).to(device)
    if tcfg.get("state_dict") is not None:
        try:
            teacher.load_state_dict(tcfg["state_dict"])
        except RuntimeError as e:  # the checkpoint's tensors are not the shapes the record's actor has
            raise TeacherError(
                f"teacher checkpoint {tcfg.get('path')} does not fit the actor its config.json describes "
                f"({state_dict_mismatch(teacher.state_dict(), tcfg['state_dict'])})"
            ) from e
    return teacher


def state_dict_mismatch(want: dict, got: dict) -> str:
    """One line naming how ``got`` differs from a model's ``want`` state dict: missing and
    unexpected keys, and the first entry of another shape."""
    parts = []
    missing, unexpected = sorted(set(want) - set(got)), sorted(set(got) - set(want))
    if missing:
        parts.append(f"{len(missing)} missing, e.g. {missing[0]}")
    if unexpected:
        parts.append(f"{len(unexpected)} unexpected, e.g. {unexpected[0]}")
    shaped = [k for k in want if k in got and tuple(want[k].shape) != tuple(got[k].shape)]
    if shaped:
        k = shaped[0]
        parts.append(f"{len(shaped)} of other shapes, e.g. {k}: {tuple(got[k].shape)} for {tuple(want[k].shape)}")
    return "; ".join(parts) or "load_state_dict refused it"


def half_weights(state_dict: dict) -> dict:
    """A network state dict with its floating tensors in float16, except the normalisers'
    statistics (keys with ``normalizer.``: a float16 mean can be off by a large fraction of a small
    std, a float16 count overflows). ``load_state_dict`` casts float16 back into a float32 model."""
    return {
        k: v.half() if torch.is_tensor(v) and v.is_floating_point() and "normalizer." not in k else v
        for k, v in state_dict.items()
    }


def pack_actor(run_dir: Path, out_dir: Path, checkpoint: str | None = None, half: bool = False) -> Path:
    """Copy a run's ``config.json`` and an actor-only checkpoint into ``out_dir``.

    A packed teacher is a valid ``--teacher`` argument (the student needs only the actor; the
    critic and optimiser state are dropped, ~4x smaller); a packed student plays, evaluates and
    exports without its teacher's checkpoint: a record that names a teacher gets its
    ``teacher_spec`` (actor class and observation groups, read from the teacher's own record where
    the run's lacks it). ``half`` stores the network weights as float16 (half the size again;
    ``load_state_dict`` casts them back into the float32 model) and keeps the observation
    normaliser's statistics in float32 (a float16 mean can be off by a large fraction of a small
    std). Returns the written checkpoint path.
    """
    run_dir, ckpt = resolve_teacher(str(run_dir), run_dir.parent, checkpoint)
    try:
        data = load_checkpoint(ckpt, map_location="cpu")
    except CheckpointError as e:
        raise TeacherError(str(e)) from e
    if not isinstance(data, dict) or "actor_state_dict" not in data:
        raise TeacherError(f"checkpoint {ckpt} has no actor_state_dict")
    try:
        record = json.loads((run_dir / "config.json").read_text())
    except (OSError, ValueError) as e:
        raise TeacherError(f"run record {run_dir / 'config.json'} unreadable: {e}") from e
    if record.get("teacher") and not record.get("teacher_spec"):
        t_record = Path(record["teacher"]).parent / "config.json"
        try:
            agent = json.loads(t_record.read_text())["agent"]
            record["teacher_spec"] = {"actor": agent["actor"], "obs_groups": agent["obs_groups"]["actor"]}
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise TeacherError(
                f"student run {run_dir} records no teacher_spec and its teacher's record {t_record} is unreadable ({e})"
            ) from e
    out_dir.mkdir(parents=True, exist_ok=True)
    actor = data["actor_state_dict"]
    if half:
        actor = half_weights(actor)
    slim = {"actor_state_dict": actor, "iter": data.get("iter"), "infos": data.get("infos")}
    dst = out_dir / ckpt.name
    atomic_torch_save(slim, dst)
    cfg_tmp = out_dir / "config.json.tmp"
    cfg_tmp.write_text(json.dumps(record, indent=2))
    os.replace(cfg_tmp, out_dir / "config.json")
    return dst


if __name__ == "__main__":
    import argparse
    import sys

    ap = argparse.ArgumentParser(description="pack a run (config.json + actor-only checkpoint)")
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--half", action="store_true", help="float16 network weights (normaliser stays float32)")
    a = ap.parse_args()
    try:
        print(pack_actor(a.run_dir, a.out_dir, a.checkpoint, a.half))
    except TeacherError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
