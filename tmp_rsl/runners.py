"""Runners: stock rsl-rl OnPolicyRunner with atomic checkpoints, and the TMP student runner."""

from __future__ import annotations

import os

import torch
from rsl_rl.runners import OnPolicyRunner


def atomic_torch_save(obj, path: str) -> None:
    """Write ``obj`` to ``path`` via a temporary file and ``os.replace`` (no half-written files)."""
    tmp = f"{path}.tmp"
    torch.save(obj, tmp)
    os.replace(tmp, path)


class AtomicOnPolicyRunner(OnPolicyRunner):
    """``OnPolicyRunner`` whose checkpoints are written atomically."""

    def save(self, path: str, infos: dict | None = None) -> None:
        saved = self.alg.save()
        saved["iter"] = self.current_learning_iteration
        saved["infos"] = infos
        atomic_torch_save(saved, path)
        self.logger.save_model(path, self.current_learning_iteration)


class TMPRunner(AtomicOnPolicyRunner):
    """Student-phase runner: the algorithm (``TMPStudent``) holds the frozen teacher given in
    ``train_cfg["teacher"]``; checkpoints carry the discriminator, aux head and the teacher's path."""

    def __init__(self, env, train_cfg: dict, log_dir: str | None = None, device: str = "cpu"):
        if not train_cfg.get("teacher"):
            raise ValueError("TMPRunner needs train_cfg['teacher'] (see tmp_rsl.teacher.load_teacher_spec)")
        super().__init__(env, train_cfg, log_dir, device)

    def save(self, path: str, infos: dict | None = None) -> None:
        infos = dict(infos or {})
        infos["teacher_checkpoint"] = self.cfg["teacher"].get("path")
        super().save(path, infos)
