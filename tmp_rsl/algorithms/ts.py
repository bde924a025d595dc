"""The original teacher-student framework (TS; Lee et al., "Learning quadrupedal locomotion over
challenging terrain", Science Robotics 2020 — the paper's ref. [12]), student phase, on rsl-rl's
``Distillation``.

Teacher (phase 1, stock PPO): :class:`tmp_rsl.models.EncoderMLPModel` acting on the proprio history
and a latent code ``z = enc_t(privileged)``. Student (phase 2, this class): an
``EncoderMLPModel`` whose encoder reads the proprio history, ``z_hat = enc_s(history)``, acting on
``[history, z_hat]``. It acts in the env itself (DAgger-style: its own state distribution), the
frozen teacher labels every visited state, and per mini-batch::

    L = MSE(a_student, a_teacher) + latent_loss_coef * MSE(z_hat, sg(z_teacher))

(action imitation + latent reconstruction). Rollout, storage, checkpoints and the teacher
handling are rsl-rl's ``Distillation``; the teacher comes from a teacher run as for TMP
(``cfg["teacher"]``, see ``tmp_rsl.teacher.load_teacher_spec``).
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.algorithms import Distillation
from rsl_rl.storage import RolloutStorage
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

from tmp_rsl.models import EncoderMLPModel
from tmp_rsl.teacher import build_teacher


class TSStudent(Distillation):
    """DAgger student of the TS baseline: action imitation + latent reconstruction."""

    def __init__(
        self,
        student: EncoderMLPModel,
        teacher: EncoderMLPModel,
        storage: RolloutStorage,
        latent_loss_coef: float = 1.0,
        num_mini_batches: int = 6,
        **kwargs,
    ) -> None:
        for name, m in (("student", student), ("teacher", teacher)):
            if not isinstance(m, EncoderMLPModel):
                raise TypeError(f"TSStudent needs an EncoderMLPModel {name}, got {type(m).__name__}")
        # rsl-rl's truncated-BPTT chunking is unused here (flat mini-batches of an MLP student)
        kwargs["gradient_length"] = kwargs.get("num_learning_epochs", 1) * storage.num_transitions_per_env
        super().__init__(student, teacher, storage, **kwargs)
        if student.encoder[-1].out_features != teacher.encoder[-1].out_features:
            raise ValueError("student and teacher latent codes differ in size")
        self.latent_loss_coef = latent_loss_coef
        self.num_mini_batches = num_mini_batches
        for p in self.teacher.parameters():
            p.requires_grad_(False)

    def update(self) -> dict[str, float]:
        self.num_updates += 1
        obs = self.storage.observations.flatten(0, 1)
        target = self.storage.privileged_actions.flatten(0, 1)
        n = obs.batch_size[0]
        mini = n // self.num_mini_batches
        sums = {"behavior": torch.zeros((), device=self.device), "latent": torch.zeros((), device=self.device)}
        count = 0
        for _ in range(self.num_learning_epochs):
            perm = torch.randperm(self.num_mini_batches * mini, device=self.device)
            for i in range(self.num_mini_batches):
                idx = perm[i * mini : (i + 1) * mini]
                batch = obs[idx]
                actions = self.student(batch)
                z_hat = self.student.last_latent
                with torch.no_grad():
                    z_t = self.teacher.encode(batch)
                behavior = self.loss_fn(actions, target[idx])
                latent = F.mse_loss(z_hat, z_t)
                loss = behavior + self.latent_loss_coef * latent
                self.optimizer.zero_grad()
                loss.backward()
                if self.is_multi_gpu:
                    self.reduce_parameters()
                if self.max_grad_norm:
                    nn.utils.clip_grad_norm_(self.student.parameters(), self.max_grad_norm)
                self.optimizer.step()
                sums["behavior"] += behavior.detach()
                sums["latent"] += latent.detach()
                count += 1
        self.student.update_normalization(obs)
        self.storage.clear()
        return {k: float(v / max(count, 1)) for k, v in sums.items()}

    @staticmethod
    def construct_algorithm(obs: TensorDict, env, cfg: dict, device: str) -> TSStudent:
        """Student from ``cfg["student"]``, frozen teacher from ``cfg["teacher"]`` (a teacher run's spec)."""
        alg_class, alg_cfg = resolve_class(cfg["algorithm"])
        student_class, student_cfg = resolve_class(cfg["student"])
        teacher = build_teacher(obs, cfg, ["student"], env.num_actions, device, "TSStudent")
        student = student_class(obs, cfg["obs_groups"], "student", env.num_actions, **student_cfg).to(device)
        storage = RolloutStorage("distillation", env.num_envs, cfg["num_steps_per_env"], obs, [env.num_actions], device)
        alg = alg_class(student, teacher, storage, device=device, **alg_cfg, multi_gpu_cfg=cfg["multi_gpu"])
        alg.teacher_loaded = True
        return alg
