"""The terrain curriculum of N worlds: which block each robot walks on, promotion and demotion.

``TerrainCurriculum`` owns each world's terrain level (row) and column, its block origin, its
spawn point and its commanded path (the commanded planar velocity integrated along the robot's
own heading since its reset: where a perfect tracker would be relative to the spawn point). On
reset the env asks it for its verdict on the ended episodes (``moves``) and applies it
(``update``); masked tensor ops only, so the step stays one CUDA graph.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from envs.mdp.math import rotate_xy_by_yaw

if TYPE_CHECKING:
    from envs.terrain import TerrainCfg, TorchTerrain

PROMOTIONS = ("block", "commanded")
DEMOTIONS = ("commanded_path", "legged_gym", "fell")


def check_terrain_curriculum_cfg(t: TerrainCfg) -> None:
    """One ``ValueError`` naming the first curriculum field of ``t`` outside its valid range."""
    if t.demotion not in DEMOTIONS:
        raise ValueError(f"terrain.demotion must be one of {DEMOTIONS}, got {t.demotion!r}")
    if t.promotion not in PROMOTIONS:
        raise ValueError(f"terrain.promotion must be one of {PROMOTIONS}, got {t.promotion!r}")
    if not 0.0 < t.promotion_fraction <= 1.0:
        raise ValueError(f"terrain.promotion_fraction must be in (0, 1], got {t.promotion_fraction}")
    if not t.promotion_min_path >= 0:
        raise ValueError(f"terrain.promotion_min_path must be >= 0 [m], got {t.promotion_min_path}")
    if not 0 <= t.max_init_level < t.num_levels:
        raise ValueError(f"terrain.max_init_level must be in [0, num_levels), got {t.max_init_level}")


class TerrainCurriculum:
    """Terrain levels and blocks of ``num_envs`` worlds (``cfg``: ``envs.terrain.TerrainCfg``)."""

    def __init__(
        self,
        cfg: TerrainCfg,
        terrain: TorchTerrain,
        num_envs: int,
        episode_length_s: float,
        env_id_offset: int,
        device: torch.device,
    ):
        check_terrain_curriculum_cfg(cfg)
        self.cfg = cfg
        self.terrain = terrain
        self.episode_length_s = episode_length_s
        n = num_envs
        self.levels = torch.randint(0, cfg.max_init_level + 1, (n,), device=device)
        """``(N,)`` long: each world's terrain level (row)."""
        self.cols = (torch.arange(n, device=device) + env_id_offset) % cfg.num_terrains
        """``(N,)`` long: each world's column (terrain type), fixed by its index."""
        self.origins = terrain.origins[self.levels, self.cols].clone()
        """``(N, 3)`` the centre of each world's block (world frame) [m]."""
        self.spawn_xy = torch.zeros(n, 2, device=device)
        """``(N, 2)`` where each robot started its episode (world xy) [m]."""
        self.cmd_path = torch.zeros(n, 2, device=device)
        """``(N, 2)`` the commanded planar velocity integrated along the robot's heading since its
        reset [m] (world frame)."""
        self.tracks_path = cfg.demotion == "commanded_path" or cfg.promotion == "commanded"
        """Whether the env integrates ``cmd_path`` each step: a rule reads it; a diagnostic that reads
        it under the other rules switches it on before the first step (a captured step keeps the
        choice it was recorded with)."""

    def integrate(self, commands: torch.Tensor, yaw: torch.Tensor, dt: float) -> None:
        """Add one step of the commands ``(N, 3)``, turned by the robots' yaw ``(N,)``, to the path."""
        self.cmd_path += dt * rotate_xy_by_yaw(commands[:, None, :2], yaw)[:, 0]

    def moves(
        self, xy: torch.Tensor, commands: torch.Tensor, fell: torch.Tensor | None = None, demotion: str | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The verdict on every world's episode so far, ``(up, down)``, both ``(N,)`` bool.

        ``xy (N, 2)``: the robots' positions; ``commands (N, 3)``: their last commands (the
        ``legged_gym`` demotion reads them); ``fell (N,)``: episodes that ended in a termination.
        Up by ``TerrainCfg.promotion``, down by ``TerrainCfg.demotion`` (never both), or by the rule
        ``demotion`` names (a diagnostic's what-if; ``"commanded_path"`` reads ``cmd_path``, which
        only ``tracks_path`` keeps); the ``"commanded"`` promotion measures the displacement from the
        spawn point along the commanded path."""
        t = self.cfg
        rule = t.demotion if demotion is None else demotion
        if rule not in DEMOTIONS:
            raise ValueError(f"demotion must be one of {DEMOTIONS}, got {rule!r}")
        dist = torch.linalg.vector_norm(xy - self.origins[:, :2], dim=1)
        up = dist > t.block_size / 2
        walked = torch.linalg.vector_norm(xy - self.spawn_xy, dim=1)
        path = torch.linalg.vector_norm(self.cmd_path, dim=1)
        if t.promotion == "commanded":  # the displacement along the commanded path, not any way
            along = ((xy - self.spawn_xy) * self.cmd_path).sum(dim=1) / path.clamp(min=1e-6)
            covered = (path >= t.promotion_min_path) & (along >= t.promotion_fraction * path)
            up = up | (covered if fell is None else covered & ~fell)
        if rule == "legged_gym":
            commanded = torch.linalg.vector_norm(commands[:, :2], dim=1) * self.episode_length_s * 0.5
            down = (dist < commanded) & ~up
        elif rule == "fell":  # a time-out is never demoted, however far it walked
            down = (torch.zeros_like(up) if fell is None else fell) & ~up
        else:
            short = walked < 0.5 * path
            down = (short if fell is None else short | fell) & ~up
        return up, down

    def update(
        self, mask: torch.Tensor, xy: torch.Tensor, commands: torch.Tensor, fell: torch.Tensor | None = None
    ) -> None:
        """Move the worlds in ``mask (N,)`` by :meth:`moves`; a robot past the last level goes to a
        random one (legged_gym)."""
        up, down = self.moves(xy, commands, fell)
        level = self.levels + up.long() - down.long()
        level = torch.where(level >= self.cfg.num_levels, torch.randint_like(level, 0, self.cfg.num_levels), level)
        level = level.clamp(min=0)
        self.levels.copy_(torch.where(mask, level, self.levels))

    def assign_blocks(self, mask: torch.Tensor) -> None:
        """Each world in ``mask (N,)`` takes the origin of its (level, column) block."""
        self.origins.copy_(torch.where(mask[:, None], self.terrain.origins[self.levels, self.cols], self.origins))

    def start_episodes(self, mask: torch.Tensor, spawn_xy: torch.Tensor) -> None:
        """Record the spawn points ``(N, 2)`` of the worlds in ``mask (N,)`` and clear their paths."""
        m1 = mask[:, None]
        self.spawn_xy.copy_(torch.where(m1, spawn_xy, self.spawn_xy))
        self.cmd_path.masked_fill_(m1, 0.0)

    def place(self, levels: torch.Tensor, cols: torch.Tensor) -> None:
        """Pin the worlds to blocks (evaluation): ``levels``, ``cols`` ``(N,)``."""
        self.levels.copy_(levels.to(self.levels.device).long())
        self.cols.copy_(cols.to(self.cols.device).long())

    def state_dict(self) -> dict[str, torch.Tensor]:
        """``terrain_levels (N,)`` (CPU copy); columns are fixed by env index, so not saved."""
        return {"terrain_levels": self.levels.cpu().clone()}

    def saved_levels(self, state: dict[str, torch.Tensor]) -> torch.Tensor:
        """The levels of :meth:`state_dict` for this many worlds (resampled with replacement for
        another world count, which keeps their distribution), clamped to the grid."""
        levels = state["terrain_levels"].to(self.levels.device).long()
        n = self.levels.shape[0]
        if levels.shape[0] != n:
            levels = levels[torch.randint(0, levels.shape[0], (n,), device=levels.device)]
        return levels.clamp(0, self.cfg.num_levels - 1)
