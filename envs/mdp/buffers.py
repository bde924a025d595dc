"""Device ring buffers: per-env delays (lags) and frame stacks.

No host syncs, no per-env loops, and all state lives in persistent device tensors updated in place,
so the env step can be captured once as a CUDA graph and replayed.
"""

from __future__ import annotations

import torch


class LagBuffer:
    """History of ``(N, D)`` samples; ``get(delay)`` returns each env's sample ``delay[i]`` pushes ago.

    ``delay = 0`` is the newest sample. ``length`` must exceed the largest delay.
    """

    def __init__(self, length: int, num_envs: int, dim: int, device: torch.device | str):
        self.length = length
        self.buf = torch.zeros(length, num_envs, dim, device=device)
        # index of the newest sample, on the device so a captured CUDA graph advances it
        self.head = torch.full((), length - 1, dtype=torch.long, device=device)
        self._rows = torch.arange(num_envs, device=device)

    def push(self, x: torch.Tensor) -> None:
        """Append ``x`` ``(N, D)`` or several samples ``(K, N, D)`` (oldest first)."""
        if x.dim() == 2:
            x = x.unsqueeze(0)
        k = x.shape[0]
        idx = (self.head + 1 + torch.arange(k, device=x.device)) % self.length
        self.buf[idx] = x
        self.head.copy_((self.head + k) % self.length)

    def get(self, delay: torch.Tensor) -> torch.Tensor:
        """Samples ``(N, D)`` delayed by ``delay (N,)`` long pushes."""
        idx = torch.remainder(self.head - delay, self.length)
        return self.buf[idx, self._rows]

    def get_many(self, delays: torch.Tensor) -> torch.Tensor:
        """Samples ``(K, N, D)`` delayed by ``delays (K, N)`` long pushes (``get`` for K delays at once)."""
        idx = torch.remainder(self.head - delays, self.length)
        return self.buf[idx, self._rows]

    def fill(self, mask: torch.Tensor, x: torch.Tensor) -> None:
        """Set the whole history of envs in ``mask (N,)`` to ``x (N, D)``."""
        self.buf.copy_(torch.where(mask[None, :, None], x[None], self.buf))


class FrameStack:
    """Stack of the last ``frames`` observations ``(N, D)`` -> ``(N, frames * D)``, oldest first."""

    def __init__(self, frames: int, num_envs: int, dim: int, device: torch.device | str):
        self.frames = frames
        self.dim = dim
        self.buf = torch.zeros(num_envs, frames * dim, device=device)

    def push(self, x: torch.Tensor, reset: torch.Tensor) -> torch.Tensor:
        """Append ``x``; envs in ``reset (N,)`` get every frame set to ``x``. Returns the stack.

        The stack is updated in place (one persistent buffer, as a captured CUDA graph needs);
        callers that keep the returned tensor across steps must clone it.
        """
        shifted = torch.cat([self.buf[:, self.dim :], x], dim=1)
        filled = x.repeat(1, self.frames)
        self.buf.copy_(torch.where(reset[:, None], filled, shifted))
        return self.buf
