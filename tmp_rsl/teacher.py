"""Find, validate and load a teacher run for the student phase.

A teacher is a run folder (``tmp_rsl.run_folder``: ``config.json`` and ``model_<it>.pt``) or an
actor-only pack of one. Every problem raises :class:`TeacherError` with one line that names what
is wrong.
"""

from __future__ import annotations

from pathlib import Path

from rsl_rl.utils import resolve_class, resolve_obs_groups

from tmp_rsl.checkpoints import CheckpointError, load_checkpoint
from tmp_rsl.run_folder import RECORD, RecordError, read_record
from tmp_rsl.run_folder import latest_checkpoint as _latest


class TeacherError(ValueError):
    """A teacher run or checkpoint that cannot be used."""


def latest_checkpoint(run_dir: Path) -> Path:
    """The ``model_<iteration>.pt`` of ``run_dir`` with the highest iteration (other names, such as
    a ``model_best.pt``, are not checkpoints of the run's own)."""
    ckpt = _latest(run_dir)
    if ckpt is None:
        raise TeacherError(f"teacher run {run_dir} has no checkpoint (model_<iteration>.pt)")
    return ckpt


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
    if not (run_dir / RECORD).is_file():
        raise TeacherError(f"teacher run {run_dir} has no {RECORD} (not written by train.py?)")
    return run_dir, ckpt


def load_teacher_spec(run_dir: Path, ckpt: Path, obs_dims: dict[str, int], num_actions: int) -> dict:
    """Teacher actor cfg + state dict, checked against the env's observation and action dims.

    Returns the dict ``TMPStudent.construct_algorithm`` expects in ``cfg["teacher"]``.
    """
    try:
        cfg = read_record(run_dir, sections=("agent",))
    except RecordError as e:
        raise TeacherError(f"teacher config unusable: {e}") from e
    agent = cfg["agent"]
    obs_groups = agent.get("obs_groups")
    groups = obs_groups.get("actor") if isinstance(obs_groups, dict) else None
    actor_cfg = agent.get("actor")
    if not groups or not actor_cfg:
        raise TeacherError(f"teacher config {run_dir / RECORD} lacks agent.actor / agent.obs_groups.actor")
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
