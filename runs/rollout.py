"""A policy rolled out in an env: per-episode tracking error and falls, and frames of env 0 for a video."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def rollout(env: Any, policy: Callable, steps: int, frames_cb: Callable[[], None] | None = None) -> dict:
    """Roll out ``steps`` control steps; per-episode mean tracking error ``||CMD_xy - v_xy||`` and falls.

    ``frames_cb()`` runs after every step (``EnvVideo.capture``). Returns ``episodes`` (ended plus
    running), ``falls`` (terminations that were no time-out), ``mean_tracking_error`` and
    ``per_episode_tracking_error``.
    """
    import torch

    obs = env.get_observations()
    n = env.num_envs
    err_sum = torch.zeros(n, device=env.device)
    length = torch.zeros(n, device=env.device)
    episodes, errors, falls = 0, [], 0
    for _ in range(steps):
        with torch.inference_mode():
            actions = policy(obs)
        cmd = env.commands[:, :2].clone()
        obs, _, dones, extras = env.step(actions)
        v = env.base_lin_vel[:, :2]
        err_sum += torch.where(dones, torch.zeros_like(err_sum), torch.linalg.vector_norm(cmd - v, dim=1))
        length += (~dones).float()
        if frames_cb is not None:
            frames_cb()
        if dones.any():
            d = dones.nonzero().flatten()
            errors += (err_sum[d] / length[d].clamp(min=1)).tolist()
            falls += int((dones & ~extras["time_outs"]).sum())
            episodes += d.numel()
            err_sum[d] = 0
            length[d] = 0
    alive = length > 0
    errors += (err_sum[alive] / length[alive]).tolist()
    return {
        "episodes": episodes + int(alive.sum()),
        "falls": falls,
        "mean_tracking_error": sum(errors) / max(len(errors), 1),
        "per_episode_tracking_error": errors,
    }


class EnvVideo:
    """Frames of env 0 from MuJoCo's offscreen renderer, a camera following the base.

    Needs a headless GL backend chosen before ``mujoco`` is imported (``deploy.render.headless_gl``).
    """

    def __init__(self, env: Any, height: int = 480, width: int = 640) -> None:
        import mujoco

        self.env = env
        self.frames: list = []
        self._mujoco = mujoco
        self._renderer = mujoco.Renderer(env.mjm, height, width)
        self._data = mujoco.MjData(env.mjm)
        self._cam = mujoco.MjvCamera()
        self._cam.distance, self._cam.elevation, self._cam.azimuth = 3.5, -20.0, 135.0

    def capture(self) -> None:
        """Render env 0's current state into ``frames``."""
        self._data.qpos[:] = self.env.sim.qpos[0].cpu().numpy()
        self._mujoco.mj_forward(self.env.mjm, self._data)
        self._cam.lookat[:] = self._data.qpos[:3]
        self._renderer.update_scene(self._data, camera=self._cam)
        self.frames.append(self._renderer.render())
