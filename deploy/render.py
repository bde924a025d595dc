"""Offscreen rendering helpers shared by ``play.py`` and ``deploy.sim2sim`` (no mujoco import here)."""

from __future__ import annotations

import ctypes.util
import os
from pathlib import Path


def headless_gl() -> str | None:
    """Pick MuJoCo's headless GL backend (EGL, else OSMesa) if none is set; must run before ``import mujoco``.

    Returns the backend, or None where neither library exists (rendering is then unavailable, but
    everything else works: mujoco fails at import if told to use a backend it cannot load).
    """
    if "MUJOCO_GL" not in os.environ:
        for backend, lib in (("egl", "EGL"), ("osmesa", "OSMesa")):
            if ctypes.util.find_library(lib):
                os.environ["MUJOCO_GL"] = backend
                break
    return os.environ.get("MUJOCO_GL")


def write_video(path: str, frames, fps: int) -> None:
    """mp4 through imageio/ffmpeg if present, else a folder of ``.npy`` frames next to ``path``."""
    try:
        import imageio.v2 as imageio

        imageio.mimwrite(path, frames, fps=fps)
    except Exception:
        import numpy as np

        out = Path(path).with_suffix("")
        out.mkdir(parents=True, exist_ok=True)
        for i, f in enumerate(frames):
            np.save(out / f"frame_{i:05d}.npy", f)
        print(f"imageio/ffmpeg unavailable: raw frames in {out}")
