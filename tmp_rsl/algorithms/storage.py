"""Rollout storage of the TMP student: rsl-rl's ``RolloutStorage`` plus the teacher's action.

``T`` = steps per env in a rollout, ``N`` = envs, ``A`` = action width, ``B`` = mini-batch size
(``T * N // num_mini_batches``). The student's update reads the teacher's action ``a^t`` at every
stored (student-visited) state next to rsl-rl's per-sample fields (``tmp_student`` module docstring).
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict


class TMPStorage(RolloutStorage):
    """Rollout storage with the teacher's action at every stored step: ``teacher_actions (T, N, A)``."""

    def __init__(
        self,
        num_envs: int,
        num_transitions_per_env: int,
        obs: TensorDict,
        actions_shape: tuple[int, ...] | list[int],
        device: str = "cpu",
    ) -> None:
        super().__init__("rl", num_envs, num_transitions_per_env, obs, actions_shape, device)
        self.teacher_actions = torch.zeros(num_transitions_per_env, num_envs, *actions_shape, device=device)

    def add_transition(self, transition: RolloutStorage.Transition) -> None:
        """Store ``transition`` (rsl-rl's fields plus ``transition.teacher_actions (N, A)``) at the current step."""
        self.teacher_actions[self.step].copy_(transition.teacher_actions)
        super().add_transition(transition)

    def flat(self, keys: list[str] | None = None) -> tuple[TensorDict, dict[str, torch.Tensor], list[torch.Tensor]]:
        """The rollout flattened to ``(T * N, ...)``: observations (the groups ``keys``, all when
        None), the per-sample fields of ``RolloutStorage.Batch`` plus ``teacher_actions``, and the
        old distribution parameters."""
        obs = self.observations if keys is None else self.observations.select(*keys)
        fields = {
            "actions": self.actions.flatten(0, 1),
            "values": self.values.flatten(0, 1),
            "returns": self.returns.flatten(0, 1),
            "old_actions_log_prob": self.actions_log_prob.flatten(0, 1),
            "advantages": self.advantages.flatten(0, 1),
            "teacher_actions": self.teacher_actions.flatten(0, 1),
        }
        return obs.flatten(0, 1), fields, [p.flatten(0, 1) for p in self.distribution_params]

    def mini_batch_generator(
        self, num_mini_batches: int, num_epochs: int = 8, keys: list[str] | None = None
    ) -> Iterator[RolloutStorage.Batch]:
        """rsl-rl's flat mini-batches of ``B`` samples plus ``batch.teacher_actions (B, A)``.

        ``keys``: the observation groups to gather into ``batch.observations`` (all when None); the
        update needs neither the teacher's privileged group nor any other group that only the
        rollout reads, and gathering it costs a copy per mini-batch.
        """
        batch_size = self.num_envs * self.num_transitions_per_env
        mini = batch_size // num_mini_batches
        indices = torch.randperm(num_mini_batches * mini, device=self.device)
        obs, fields, old_params = self.flat(keys)
        for _ in range(num_epochs):
            for i in range(num_mini_batches):
                idx = indices[i * mini : (i + 1) * mini]
                yield make_batch(obs[idx], {k: v[idx] for k, v in fields.items()}, [p[idx] for p in old_params])


def make_batch(
    obs: TensorDict, fields: dict[str, torch.Tensor], old_params: list[torch.Tensor]
) -> RolloutStorage.Batch:
    """``RolloutStorage.Batch`` of ``TMPStorage.flat``-style pieces (``(B, ...)`` rows each), with
    ``batch.teacher_actions (B, A)``."""
    batch = RolloutStorage.Batch(
        observations=obs,
        old_distribution_params=tuple(old_params),
        **{k: v for k, v in fields.items() if k != "teacher_actions"},
    )
    batch.teacher_actions = fields["teacher_actions"]
    return batch
