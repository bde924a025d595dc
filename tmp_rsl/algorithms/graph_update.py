"""The TMP student's update over static mini-batch buffers, optionally replayed as one CUDA graph.

``cuda_graph_update``: every shuffled mini-batch is gathered (``index_select(..., out=)``) into the
same static tensors, and the mini-batch step reads only those, so on CUDA the step is recorded once
as a CUDA graph (after ``GRAPH_WARMUP_STEPS`` eager steps on a side stream) and replayed for every
later mini-batch: the host-side cost of ~600 ops per mini-batch goes away. A capture that fails
warns and the same static-buffer step runs eagerly from then on. ``cuda_graph_update_eager`` runs
that path eagerly on any device (the tests compare it with the regular mini-batch loop).

``B`` = mini-batch size (``T * N // num_mini_batches``), ``K`` = number of logged terms.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import torch
from tensordict import TensorDict

from tmp_rsl.algorithms.storage import make_batch

StepFn = Callable[[], tuple[list[str], torch.Tensor]]
"""One mini-batch step on the static buffers: the names and the stacked values ``(K,)`` of the logged terms."""


class GraphUpdateMixin:
    """The static buffers, the captured graph and the update loop over them, for ``TMPStudent``.

    The host class provides rsl-rl's PPO attributes (``storage`` a ``TMPStorage``, ``device``,
    ``num_mini_batches``, ``num_learning_epochs``, ``is_multi_gpu``, ``schedule``), the two
    optimisers ``optimizer`` and ``disc_optimizer``, and ``_minibatch_step(batch)`` returning the
    names and the stacked values ``(K,)`` of the logged terms with no host syncs.
    """

    GRAPH_WARMUP_STEPS = 3
    """Eager mini-batch steps (on a side stream) before the update step is captured."""

    def _init_graph_update(self, cuda_graph_update: bool) -> None:
        """The switches and the empty buffer / graph state (called before the optimisers are made,
        which are capturable where ``graph_update_active``)."""
        self.cuda_graph_update = cuda_graph_update
        self.cuda_graph_update_eager = False
        """Tests: run the static-buffer update path eagerly (what ``cuda_graph_update`` captures)."""
        self._static: dict | None = None
        """``{"mini": B, "obs": {group: (B, ...)}, "src": {field: (B, ...)}, "old": [(B, ...)]}``."""
        self._graph: torch.cuda.CUDAGraph | None = None
        self._graph_warm = 0

    def _release_graph(self) -> None:
        """Forget the buffers and the graph (a load replaces the optimiser state tensors the graph
        reads): the next update allocates and captures again."""
        self._static, self._graph = None, None

    @property
    def graph_update_active(self) -> bool:
        """``cuda_graph_update`` applies: CUDA, one process, fixed learning rate."""
        return (
            self.cuda_graph_update
            and torch.device(self.device).type == "cuda"
            and not self.is_multi_gpu
            and self.schedule != "adaptive"
        )

    def _update_static(self, keys: list[str], capture: bool) -> tuple[list[str], torch.Tensor]:
        """The update over static mini-batch buffers: rsl-rl's shuffled mini-batches are gathered
        into the same tensors every time, and ``_minibatch_step`` reads only those, so with
        ``capture`` (CUDA) the step is recorded once as a CUDA graph and replayed (the host-side
        cost of ~600 ops per mini-batch goes away); without it the same path runs eagerly.
        Returns the names and the summed logged terms ``(K,)``."""
        st = self.storage
        mini = (st.num_envs * st.num_transitions_per_env) // self.num_mini_batches
        obs, src, old = st.flat(keys)
        if self._static is None or self._static["mini"] != mini:

            def like(t: torch.Tensor) -> torch.Tensor:
                return torch.empty((mini, *t.shape[1:]), dtype=t.dtype, device=t.device)

            self._static = {
                "mini": mini,
                "obs": {k: like(obs[k]) for k in keys},
                "src": {k: like(v) for k, v in src.items()},
                "old": [like(p) for p in old],
            }
            self._graph = None
            self._graph_warm = 0
        b = self._static

        def step() -> tuple[list[str], torch.Tensor]:
            static_obs = TensorDict(b["obs"], batch_size=[mini], device=self.device)
            return self._minibatch_step(make_batch(static_obs, b["src"], b["old"]))

        indices = torch.randperm(self.num_mini_batches * mini, device=self.device)
        names: list[str] = []
        sums: torch.Tensor | None = None
        for _ in range(self.num_learning_epochs):
            for i in range(self.num_mini_batches):
                idx = indices[i * mini : (i + 1) * mini]
                for k in keys:
                    torch.index_select(obs[k], 0, idx, out=b["obs"][k])
                for k, v in src.items():
                    torch.index_select(v, 0, idx, out=b["src"][k])
                for p, buf in zip(old, b["old"], strict=True):
                    torch.index_select(p, 0, idx, out=buf)
                warm = capture and self._graph is None and self._graph_warm < self.GRAPH_WARMUP_STEPS
                if warm:
                    self._warm_up(step)
                elif capture and self._graph is None:
                    try:
                        self._capture_step(step)
                    except Exception as e:  # keep training: the same static-buffer step, eagerly
                        warnings.warn(
                            f"TMPStudent: CUDA graph capture of the update failed ({type(e).__name__}: {e}); "
                            "the update runs eagerly from now on (cuda_graph_update off)",
                            stacklevel=2,
                        )
                        self.cuda_graph_update, capture = False, False
                        self._graph, self._graph_warm = None, 0
                        self.optimizer.zero_grad(set_to_none=True)  # drop gradients of the aborted capture
                        self.disc_optimizer.zero_grad(set_to_none=True)
                if not capture:
                    names, out = step()
                elif warm:
                    names, out = self._warm_names, self._warm_out
                else:
                    self._graph.replay()
                    names, out = self._graph_names, self._graph_out
                sums = out.clone() if sums is None else sums + out
        return names, sums

    def _warm_up(self, step: StepFn) -> None:
        """One eager mini-batch step on a side stream before capture (outputs in ``_warm_*``)."""
        side = torch.cuda.Stream(self.device)
        side.wait_stream(torch.cuda.current_stream(self.device))
        with torch.cuda.stream(side):
            self._warm_names, self._warm_out = step()
        torch.cuda.current_stream(self.device).wait_stream(side)
        self._graph_warm += 1

    def _capture_step(self, step: StepFn) -> None:
        """Record ``step`` as the update's CUDA graph (``_graph``); capture does not run it."""
        self.optimizer.zero_grad(set_to_none=True)
        self.disc_optimizer.zero_grad(set_to_none=True)
        graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(graph):
            self._graph_names, self._graph_out = step()
        self._graph = graph
