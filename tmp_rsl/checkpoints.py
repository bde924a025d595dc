"""Checkpoint files of a run folder: safe loading, atomic saving, finding the latest, pruning.

Checkpoints hold tensors in plain containers (dicts, lists, numbers, strings), which
``torch.load(..., weights_only=True)`` reads without running code from the file. A file that needs
more than that (an arbitrary pickled object) is refused with :class:`CheckpointError`: loading it
the unrestricted way would execute whatever it names.

A run folder's checkpoints are ``model_<iteration>.pt``; other ``model_*.pt`` names (a user's
``model_best.pt``) are left alone and never count as the latest.
"""

from __future__ import annotations

import os
import pickle
import re
from pathlib import Path
from typing import Any

import torch

CHECKPOINT_NAME = re.compile(r"model_(\d+)\.pt")
"""A run's own checkpoint name: ``model_<iteration>.pt``."""


class CheckpointError(ValueError):
    """A checkpoint file that cannot be used: unreadable, or holding more than tensors and plain data."""


def load_checkpoint(path: str | Path, map_location: Any = None) -> Any:
    """``torch.load(path, weights_only=True)``; raises :class:`CheckpointError` with one line for a
    file that is missing, corrupt, or holds objects other than tensors and plain containers."""
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:
        found = re.search(r"Unsupported global: GLOBAL (\S+)", str(e))
        if found is None:  # the unpickler met something that is no pickle of a torch file
            raise CheckpointError(f"checkpoint {path} cannot be read: not a torch checkpoint (corrupt?)") from e
        raise CheckpointError(
            f"checkpoint {path} holds an object other than tensors and plain data ({found.group(1)}); "
            "refused, since loading it could run code from the file"
        ) from e
    except (OSError, RuntimeError, EOFError, ValueError) as e:  # missing, truncated, not a torch file
        msg = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise CheckpointError(f"checkpoint {path} cannot be read: {type(e).__name__}: {msg}") from e


def atomic_torch_save(obj: Any, path: str | Path) -> None:
    """Write ``obj`` to ``path`` via ``<path>.tmp`` and ``os.replace`` (no half-written files)."""
    tmp = f"{path}.tmp"
    torch.save(obj, tmp)
    os.replace(tmp, path)


def checkpoint_iteration(path: Path) -> int | None:
    """The iteration of a ``model_<iteration>.pt`` file name, None for any other name."""
    m = CHECKPOINT_NAME.fullmatch(path.name)
    return int(m.group(1)) if m else None


def run_checkpoints(run_dir: Path) -> list[Path]:
    """The run's ``model_<iteration>.pt`` files, oldest iteration first (other names left out)."""
    found = [(checkpoint_iteration(p), p) for p in Path(run_dir).glob("model_*.pt")]
    return [p for it, p in sorted((it, p) for it, p in found if it is not None)]


def prune_checkpoints(run_dir: Path, keep_last: int, keep_every: int = 0, current: int | None = None) -> list[Path]:
    """Remove all but the ``keep_last`` newest ``model_<iteration>.pt`` files of ``run_dir``, and
    keep every one whose iteration is a multiple of ``keep_every`` too. ``keep_last`` 0 keeps all;
    ``keep_every`` 0 keeps no extra ones. Files of other names are never touched. ``current``: the
    iteration just saved; checkpoints past it (a run resumed from an older checkpoint) are left
    alone and do not count among the newest, so the resumed branch keeps its own. Returns the
    removed paths."""
    if keep_last <= 0:
        return []
    ckpts = run_checkpoints(run_dir)
    if current is not None:
        ckpts = [p for p in ckpts if checkpoint_iteration(p) <= current]
    removed = []
    for p in ckpts[:-keep_last]:
        it = checkpoint_iteration(p)
        if keep_every > 0 and it is not None and it % keep_every == 0:
            continue
        p.unlink(missing_ok=True)
        removed.append(p)
    return removed


def remove_stale_temporaries(run_dir: Path) -> list[Path]:
    """Remove ``model_*.pt.tmp`` files of ``run_dir`` (left by a save that was interrupted before its
    ``os.replace``); returns them."""
    stale = sorted(Path(run_dir).glob("model_*.pt.tmp"))
    for p in stale:
        p.unlink(missing_ok=True)
    return stale
