"""The env's control step as CUDA graphs: captured once, replayed every step.

On CUDA with ``SimCfg.use_cuda_graph`` and ``graph_scope`` ``"env"`` or ``"split"`` the step runs
eagerly for ``StepGraph.WARMUP_STEPS`` steps (kernel compilation, allocator warm-up) and is then
captured: ``"env"`` as one graph (torch ops and MuJoCo-Warp kernels on one stream), ``"split"`` as
two graphs of torch work around the physics' own warp graph. Every later step replays them. A failed
capture falls back from ``"env"`` to ``"split"``, and from ``"split"`` to eager torch work. On the
CPU, and under ``graph_scope="physics"``, the torch work runs eagerly around the physics' own graph
(``envs.sim.Simulation.step``).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING

import torch
import warp as wp
from torch.profiler import record_function

if TYPE_CHECKING:
    from envs.sim import Simulation


class StepGraph:
    """One control step, ``pre()``, the physics substeps of ``sim``, ``post()``, run eagerly or as
    captured CUDA graphs (the module docstring says when).

    ``pre`` and ``post`` update ``owner``'s persistent tensors in place; attributes they assign anew
    (derived state, the observation TensorDict, the log) point into the graph's memory once
    captured. Those are remembered at capture and restored on ``owner`` after each replay, so eager
    code in between (``place_envs``) cannot leave stale references behind.
    """

    WARMUP_STEPS = 3
    """Eager steps before capture (kernel compilation, allocator warm-up)."""

    def __init__(self, owner: object, pre: Callable[[], None], sim: Simulation, post: Callable[[], None]):
        self.owner = owner
        self.pre, self.sim, self.post = pre, sim, post
        self.device = sim.torch_device
        self.scope = sim.cfg.graph_scope
        """``SimCfg.graph_scope``, or the scope a failed capture fell back to."""
        self.enabled = sim.cfg.use_cuda_graph and self.device.type == "cuda" and self.scope in ("env", "split")
        """The step is to be captured (after the warm-up): CUDA, ``use_cuda_graph``, scope ``env`` or ``split``."""
        self.graphs: list[torch.cuda.CUDAGraph] = []
        self.streams: list[torch.cuda.Stream] = []
        self.attrs: dict = {}
        """``owner``'s attributes that the captured step assigns, as the capture left them."""
        self.eager_steps = 0

    @property
    def captured(self) -> bool:
        """The step replays captured graphs."""
        return bool(self.graphs)

    def step(self) -> None:
        """Run one control step: replay the graphs, or run it eagerly (and capture it once warm)."""
        if self.graphs:
            if self.scope == "env":
                self.graphs[0].replay()
            else:  # split: torch graph, warp physics graph, torch(+warp resets) graph
                self.graphs[0].replay()
                self.sim.step()
                self.graphs[1].replay()
            self.owner.__dict__.update(self.attrs)  # views of the graphs' outputs (no device work)
            return
        inline = self.enabled and self.scope == "env"
        self.pre()
        with record_function("env/physics"):
            self.sim.step(inline=inline)
        self.post()
        self.eager_steps += 1
        if self.enabled and self.eager_steps >= self.WARMUP_STEPS:
            try:
                self._capture_step()
            except Exception as e:  # keep training: split graphs, else eager torch + warp-graph physics
                fallback = "split" if self.scope == "env" else None
                warnings.warn(
                    f"CUDA graph capture ({self.scope}) failed ({e}); using {fallback or 'eager torch'}",
                    stacklevel=3,
                )
                self.scope = fallback or self.scope
                self.enabled = fallback is not None
                self.eager_steps = 0

    def _capture(self, fn: Callable[[], None]) -> torch.cuda.CUDAGraph:
        """Capture ``fn()`` (torch and warp kernels on one stream) as a CUDA graph."""
        stream = torch.cuda.Stream(self.device)
        stream.wait_stream(torch.cuda.current_stream(self.device))
        graph = torch.cuda.CUDAGraph()
        ws = wp.stream_from_torch(stream)
        with torch.cuda.graph(graph, stream=stream, capture_error_mode="thread_local"):
            with wp.ScopedDevice(self.sim.wp_device), wp.ScopedStream(ws, sync_enter=False):
                wp.capture_begin(stream=ws, external=True, capture_mode=wp.CaptureMode.THREAD_LOCAL)
                try:
                    fn()
                finally:
                    wp.capture_end(stream=ws)
        torch.cuda.current_stream(self.device).wait_stream(stream)
        self.streams.append(stream)
        return graph

    def _capture_step(self) -> None:
        """Capture the step: one graph (scope ``env``) or pre/post graphs around the physics (``split``).

        Capture records work without running it, so the state is untouched. The owner's attributes
        that the capture assigned are kept in ``attrs``; an aborted capture restores the owner's
        attributes as they were.
        """
        torch.cuda.synchronize(self.device)
        before = dict(self.owner.__dict__)
        try:
            if self.scope == "env":

                def full() -> None:
                    self.pre()
                    self.sim.step(inline=True)
                    self.post()

                graphs = [self._capture(full)]
            else:
                graphs = [self._capture(self.pre), self._capture(self.post)]
        except Exception:
            self.owner.__dict__.clear()
            self.owner.__dict__.update(before)  # drop references into the aborted capture
            raise
        self.attrs = {k: v for k, v in self.owner.__dict__.items() if k not in before or before[k] is not v}
        self.graphs = graphs
