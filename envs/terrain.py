"""Curriculum terrain: a grid of ``num_levels x num_terrains`` blocks in one MuJoCo heightfield.

Layout (world frame == terrain frame, metres): block (level ``i``, column ``j``) covers
``x in [border + i*L, border + (i+1)*L]``, ``y in [border + j*L, border + (j+1)*L]`` with
``L = block_size``. Difficulty grows with the level (x); the column fixes the terrain type, in the
paper's proportions per level (4 rough, 4 discrete, 3 up-slopes, 3 down-slopes, 3 stairs up,
3 stairs down). Every block keeps a flat spawn platform in its centre; "up" types rise away from
the platform (the robot climbs when it walks out), "down" types fall away from it.

Heights are stored as a ``(ny, nx)`` grid of corner samples (``heights[iy, ix]`` at
``x = ix * h_scale``, ``y = iy * h_scale``) that MuJoCo triangulates; the same grid serves the
height-map observation and foot heights on the torch side (bilinear lookup, no ray casts).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
import torch


class TerrainType(enum.IntEnum):
    """Terrain type of a column. ``EVAL_GROUPS`` maps them to the paper's 4 evaluation types."""

    ROUGH = 0
    DISCRETE = 1
    SLOPE_UP = 2
    SLOPE_DOWN = 3
    STAIRS_UP = 4
    STAIRS_DOWN = 5
    FLAT = 6


# The paper's evaluation (Figs. 5-6) groups the terrains into 4 types.
EVAL_GROUPS: dict[str, tuple[TerrainType, ...]] = {
    "discrete": (TerrainType.DISCRETE,),
    "rough_slope": (TerrainType.ROUGH,),
    "slope": (TerrainType.SLOPE_UP, TerrainType.SLOPE_DOWN),
    "stairs": (TerrainType.STAIRS_UP, TerrainType.STAIRS_DOWN),
}

# The same with the up and down halves apart (``evaluate.py --split_types``): one group per terrain type.
SPLIT_GROUPS: dict[str, tuple[TerrainType, ...]] = {
    "discrete": (TerrainType.DISCRETE,),
    "rough_slope": (TerrainType.ROUGH,),
    "slope_up": (TerrainType.SLOPE_UP,),
    "slope_down": (TerrainType.SLOPE_DOWN,),
    "stairs_up": (TerrainType.STAIRS_UP,),
    "stairs_down": (TerrainType.STAIRS_DOWN,),
}


@dataclass
class TerrainCfg:
    """Terrain curriculum (paper Sec. II.D and the environment-parameter table)."""

    kind: str = "curriculum"
    """"curriculum" (heightfield of the full grid) or "flat" (a plane; no curriculum)."""
    num_levels: int = 20
    """Difficulty levels (rows along x)."""
    num_terrains: int = 20
    """Terrain instances per level (columns along y)."""
    block_size: float = 8.0
    """Edge of one square terrain block [m] (table: 8 m x 8 m)."""
    horizontal_scale: float = 0.1
    """Heightfield sample spacing [m]."""
    border: float = 4.0
    """Flat border around the grid [m]."""
    platform_size: float = 2.0
    """Flat spawn platform at each block's centre [m]."""
    proportions: dict[str, int] = field(
        default_factory=lambda: {
            "rough": 4,
            "discrete": 4,
            "slope_up": 3,
            "slope_down": 3,
            "stairs_up": 3,
            "stairs_down": 3,
        }
    )
    """Columns of each type per level; the counts are scaled to ``num_terrains``."""
    max_slope: float = 0.4
    """Slope at the top level [rad] (0.4 rad = 22.92 deg); level 0 is flat."""
    rough_noise: tuple[float, float] = (0.05, 0.05)
    """Uniform noise amplitude on rough slopes at level 0 and at the top level [m] (paper: +-5 cm
    on every level)."""
    stair_height: tuple[float, float] = (0.05, 0.2495)
    """Step height at level 0 and at the top level [m]."""
    stair_width: float = 0.3
    """Tread depth [m]."""
    obstacle_height: tuple[float, float] = (0.05, 0.24)
    """Discrete obstacle height at level 0 and at the top level [m]."""
    obstacle_size: tuple[float, float] = (0.4, 1.2)
    """Discrete obstacle edge length range [m]."""
    num_obstacles: int = 20
    """Obstacles per discrete block."""
    demotion: str = "commanded_path"
    """Who the curriculum demotes on reset (who it promotes: ``promotion``).
    ``"commanded_path"``: robots that fell, and robots that ended the episode less than half as
    far from their spawn point as their commands asked for (the commanded planar velocity
    integrated along the robot's own heading over the episode), so a perfect tracker is never
    demoted. ``"legged_gym"``: robots closer to the block centre than ``|cmd_xy| x
    episode_length_s / 2`` for the last command (legged_gym, Isaac Lab); with yaw-rate commands
    resampled every 10 s it demotes 41 % of perfect trackers at the initial 0.5 m/s range
    (``python docs/scripts/curriculum_oracle.py --task casbot_teacher_paper --set
    env.terrain.demotion=legged_gym``; docs/paper_mapping.md, "Terrain curriculum"). ``"fell"``:
    only robots whose episode ended in a fall (unitree_rl_lab PR #60: no demotion on time-outs,
    which kept its flat levels stuck), so a robot stays on every level it survives and the
    terrain, not the tracking, decides where it trains; the default recipe's rule
    (``cfg.casbot.commanded_walking``; the paper's table keeps ``"commanded_path"``)."""
    promotion: str = "block"
    """Who the curriculum promotes on reset. ``"block"`` (legged_gym): robots that walked out of
    their block, more than ``block_size / 2`` from the block centre. ``"commanded"``: those, and
    robots that did not fall, were commanded at least ``promotion_min_path`` metres and walked at
    least ``promotion_fraction`` of it (their displacement from the spawn point along the
    commanded path): a fixed half block is out of reach for slow commands (mjlab scales it with
    the commanded distance)."""
    promotion_fraction: float = 0.8
    """``"commanded"`` promotion: share of the commanded path a robot must cover."""
    promotion_min_path: float = 2.0
    """``"commanded"`` promotion: shortest commanded path [m] that can promote (standing earns none)."""
    max_init_level: int = 0
    """Robots start at levels ``[0, max_init_level]`` (paper: all start at level 0)."""
    curriculum: bool = True
    """Game-inspired promote/demote on reset (legged_gym)."""
    seed: int = 0
    """Seed of the terrain generator (the same seed gives the same terrain)."""
    hfield_tile_blocks: int = 2
    """The grid goes to MuJoCo as square heightfield tiles of this many blocks per side (edge
    samples shared, so the surface is continuous); 0 = one heightfield for the whole grid.
    MuJoCo-Warp's float32 heightfield collision degrades with the distance from the heightfield's
    frame: on the 168 m grid of 20 x 20 blocks, robots at level 0 (76 m from the centre) blew up
    (non-finite or |qvel| > 100) in 0.5 % of world-steps under random actions, near the centre in
    0.03 %; with 16 m tiles every robot is within ~11 m of its tile's frame (measurements in
    docs/results.md)."""


_TYPE_ORDER = {
    "rough": TerrainType.ROUGH,
    "discrete": TerrainType.DISCRETE,
    "slope_up": TerrainType.SLOPE_UP,
    "slope_down": TerrainType.SLOPE_DOWN,
    "stairs_up": TerrainType.STAIRS_UP,
    "stairs_down": TerrainType.STAIRS_DOWN,
}


def column_types(cfg: TerrainCfg) -> np.ndarray:
    """Terrain type of each column, ``(num_terrains,)`` int, in the configured proportions."""
    counts = np.array([cfg.proportions[k] for k in _TYPE_ORDER], dtype=float)
    if (counts < 0).any() or counts.sum() <= 0:
        raise ValueError(f"terrain proportions must be non-negative with a positive sum, got {cfg.proportions}")
    edges = np.cumsum(counts / counts.sum())
    types = list(_TYPE_ORDER.values())
    out = np.empty(cfg.num_terrains, dtype=np.int64)
    for j in range(cfg.num_terrains):
        u = (j + 0.5) / cfg.num_terrains
        out[j] = int(types[int(np.searchsorted(edges, u))])
    return out


def _difficulty(level: int, num_levels: int) -> float:
    return level / max(num_levels - 1, 1)


def _block(cfg: TerrainCfg, ttype: int, difficulty: float, rng: np.random.Generator) -> np.ndarray:
    """Heights of one block, ``(n, n)`` with ``n = block_size / horizontal_scale`` samples."""
    n = int(round(cfg.block_size / cfg.horizontal_scale))
    hs = cfg.horizontal_scale
    c = (np.arange(n) + 0.5) * hs - cfg.block_size / 2.0  # sample centres relative to block centre
    xx, yy = np.meshgrid(c, c)  # [iy, ix]
    # Chebyshev distance from the platform edge (0 on the platform)
    dist = np.clip(np.maximum(np.abs(xx), np.abs(yy)) - cfg.platform_size / 2.0, 0.0, None)
    on_platform = dist <= 0.0
    h = np.zeros((n, n))
    if ttype in (TerrainType.SLOPE_UP, TerrainType.SLOPE_DOWN, TerrainType.ROUGH):
        slope = np.tan(difficulty * cfg.max_slope)
        sign = 1.0 if ttype == TerrainType.SLOPE_UP else -1.0
        if ttype == TerrainType.ROUGH:
            sign = rng.choice([-1.0, 1.0])
        h = sign * slope * dist
        if ttype == TerrainType.ROUGH:
            amp = cfg.rough_noise[0] + difficulty * (cfg.rough_noise[1] - cfg.rough_noise[0])
            noise = rng.uniform(-amp, amp, size=(n, n))
            h = h + np.where(on_platform, 0.0, noise)
    elif ttype in (TerrainType.STAIRS_UP, TerrainType.STAIRS_DOWN):
        step = cfg.stair_height[0] + difficulty * (cfg.stair_height[1] - cfg.stair_height[0])
        sign = 1.0 if ttype == TerrainType.STAIRS_UP else -1.0
        h = sign * step * np.ceil(dist / cfg.stair_width)
    elif ttype == TerrainType.DISCRETE:
        height = cfg.obstacle_height[0] + difficulty * (cfg.obstacle_height[1] - cfg.obstacle_height[0])
        for _ in range(cfg.num_obstacles):
            wx, wy = rng.uniform(*cfg.obstacle_size, size=2)
            cx, cy = rng.uniform(-cfg.block_size / 2, cfg.block_size / 2, size=2)
            mask = (np.abs(xx - cx) < wx / 2) & (np.abs(yy - cy) < wy / 2)
            h = np.where(mask, rng.choice([-1.0, 1.0]) * height, h)
        h = np.where(on_platform, 0.0, h)
    return h


class Terrain:
    """Generated terrain grid plus torch helpers for height lookup and env placement.

    Attributes:
        heights: ``(ny, nx)`` float32 numpy array of corner heights [m].
        types: ``(num_terrains,)`` terrain type of each column.
        origins: ``(num_levels, num_terrains, 3)`` spawn point of each block (platform centre).
    """

    def __init__(self, cfg: TerrainCfg):
        self.cfg = cfg
        if cfg.kind not in ("curriculum", "flat"):
            raise ValueError(f"terrain kind must be 'curriculum' or 'flat', got {cfg.kind!r}")
        if cfg.num_levels < 1 or cfg.num_terrains < 1:
            raise ValueError("terrain needs num_levels >= 1 and num_terrains >= 1")
        self.types = column_types(cfg) if cfg.kind == "curriculum" else np.full(cfg.num_terrains, TerrainType.FLAT)
        hs = cfg.horizontal_scale
        nb = int(round(cfg.block_size / hs))
        nborder = int(round(cfg.border / hs))
        nx = cfg.num_levels * nb + 2 * nborder + 1
        ny = cfg.num_terrains * nb + 2 * nborder + 1
        heights = np.zeros((ny, nx), dtype=np.float64)
        rng = np.random.default_rng(cfg.seed)
        if cfg.kind == "curriculum":
            for i in range(cfg.num_levels):
                d = _difficulty(i, cfg.num_levels)
                for j in range(cfg.num_terrains):
                    blk = _block(cfg, int(self.types[j]), d, rng)
                    x0 = nborder + i * nb
                    y0 = nborder + j * nb
                    heights[y0 : y0 + nb, x0 : x0 + nb] = blk
        self.heights = heights.astype(np.float32)
        self.size_x = (nx - 1) * hs
        self.size_y = (ny - 1) * hs
        origins = np.zeros((cfg.num_levels, cfg.num_terrains, 3))
        for i in range(cfg.num_levels):
            for j in range(cfg.num_terrains):
                x = cfg.border + (i + 0.5) * cfg.block_size
                y = cfg.border + (j + 0.5) * cfg.block_size
                origins[i, j] = (x, y, self.height_at_np(x, y))
        self.origins = origins

    # ------------------------------------------------------------------ host helpers
    def height_at_np(self, x: float, y: float) -> float:
        """Bilinear height at one point (host side; used for setup only)."""
        hs = self.cfg.horizontal_scale
        ix = np.clip(x / hs, 0, self.heights.shape[1] - 1.001)
        iy = np.clip(y / hs, 0, self.heights.shape[0] - 1.001)
        x0, y0 = int(ix), int(iy)
        fx, fy = ix - x0, iy - y0
        h = self.heights
        return float(
            (1 - fx) * (1 - fy) * h[y0, x0]
            + fx * (1 - fy) * h[y0, x0 + 1]
            + (1 - fx) * fy * h[y0 + 1, x0]
            + fx * fy * h[y0 + 1, x0 + 1]
        )

    def mujoco_hfields(self) -> list[tuple[np.ndarray, list[float], list[float], int, int]]:
        """The grid as MuJoCo heightfield tiles (``cfg.hfield_tile_blocks``; 0 = one tile).

        Returns per tile ``(data, size, pos, nrow, ncol)``: normalised data ``(nrow*ncol,)`` in
        [0, 1] row-major with row 0 at minimum y, ``size = [rx, ry, elevation_range,
        base_thickness]`` and the geom ``pos`` (tile centre, z = the tile's minimum height).
        Neighbouring tiles share their edge samples.
        """
        ny, nx = self.heights.shape
        hs = self.cfg.horizontal_scale
        k = self.cfg.hfield_tile_blocks * int(round(self.cfg.block_size / hs))

        def bounds(n: int) -> list[int]:
            if k <= 0:
                return [0, n - 1]
            tiles = max(1, int(np.ceil((n - 1) / k)))
            return [int(round(b)) for b in np.linspace(0, n - 1, tiles + 1)]

        out = []
        by, bx = bounds(ny), bounds(nx)
        for y0, y1 in zip(by[:-1], by[1:], strict=True):
            for x0, x1 in zip(bx[:-1], bx[1:], strict=True):
                h = self.heights[y0 : y1 + 1, x0 : x1 + 1]
                hmin, hmax = float(h.min()), float(h.max())
                rng = max(hmax - hmin, 1e-3)
                data = ((h - hmin) / rng).reshape(-1)
                size = [(x1 - x0) * hs / 2.0, (y1 - y0) * hs / 2.0, rng, 1.0]
                pos = [(x0 + x1) * hs / 2.0, (y0 + y1) * hs / 2.0, hmin]
                out.append((data, size, pos, y1 - y0 + 1, x1 - x0 + 1))
        return out


class TorchTerrain:
    """Device-side copy of the height grid with batched bilinear lookup."""

    def __init__(self, terrain: Terrain, device: torch.device | str):
        self.terrain = terrain
        self.heights = torch.as_tensor(terrain.heights, device=device)
        self.hs = terrain.cfg.horizontal_scale
        self.ny, self.nx = self.heights.shape
        self._flat = self.heights.reshape(-1)
        self._lower = torch.zeros(2, device=device)
        self._upper = torch.tensor([self.nx - 1.001, self.ny - 1.001], device=device)
        self._corners = torch.tensor([0, 1, self.nx, self.nx + 1], device=device)  # flat offsets
        self.origins = torch.as_tensor(terrain.origins, dtype=torch.float32, device=device)
        self.types = torch.as_tensor(terrain.types, dtype=torch.long, device=device)

    def height_at(self, xy: torch.Tensor) -> torch.Tensor:
        """Terrain height below points ``xy`` ``(..., 2)`` -> ``(...)`` (bilinear; clamped to the grid).

        12 kernels per call (the env calls it 5 times per step): one gather of the 4 corner samples
        from the flat grid, two lerps.
        """
        xy = torch.nan_to_num(xy, nan=0.0)  # a diverged world must not break the lookup of the others
        g = torch.clamp(xy / self.hs, self._lower, self._upper)  # grid coordinates (x, y)
        g0 = g.floor()
        f = g - g0
        i = g0.long()
        idx = i[..., 1] * self.nx + i[..., 0]
        h = self._flat[idx[..., None] + self._corners]  # (..., 4): h00, h01, h10, h11
        hx = torch.lerp(h[..., 0::2], h[..., 1::2], f[..., 0:1])  # along x at y0 and y0 + 1
        return torch.lerp(hx[..., 0], hx[..., 1], f[..., 1])
