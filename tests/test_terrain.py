import math

import mujoco
import numpy as np
import torch

from cfg import paper_teacher_env_cfg, teacher_env_cfg
from envs.robots.casbot_se import casbot_se_cfg
from envs.scene import build_model
from envs.terrain import Terrain, TerrainCfg, TerrainType, TorchTerrain, column_types


def test_column_proportions_per_level():
    t = column_types(TerrainCfg())
    counts = {tt: int((t == tt).sum()) for tt in TerrainType if tt != TerrainType.FLAT}
    assert counts == {
        TerrainType.ROUGH: 4,
        TerrainType.DISCRETE: 4,
        TerrainType.SLOPE_UP: 3,
        TerrainType.SLOPE_DOWN: 3,
        TerrainType.STAIRS_UP: 3,
        TerrainType.STAIRS_DOWN: 3,
    }


def _block(ter, i, j):
    cfg = ter.cfg
    nb = int(round(cfg.block_size / cfg.horizontal_scale))
    n0 = int(round(cfg.border / cfg.horizontal_scale))
    return ter.heights[n0 + j * nb : n0 + (j + 1) * nb, n0 + i * nb : n0 + (i + 1) * nb]


def test_difficulty_grows_with_level_and_hits_paper_ranges():
    cfg = TerrainCfg(num_levels=20)
    ter = Terrain(cfg)
    cols = {TerrainType(int(v)): j for j, v in enumerate(ter.types)}
    # slope: 0 deg at level 0, 22.92 deg (0.4 rad) at the top
    s_top = _block(ter, 19, cols[TerrainType.SLOPE_UP])
    grad = np.abs(np.diff(s_top[40])).max() / cfg.horizontal_scale
    assert abs(math.atan(grad) - 0.4) < 1e-3
    assert np.abs(_block(ter, 0, cols[TerrainType.SLOPE_UP])).max() < 1e-6
    # stairs: 5 cm steps at level 0, 24.95 cm at the top
    for lvl, step in ((0, 0.05), (19, 0.2495)):
        st = _block(ter, lvl, cols[TerrainType.STAIRS_DOWN])
        assert abs(np.abs(np.diff(st[40])).max() - step) < 1e-5
    # obstacles: 5 cm at level 0, 24 cm at the top
    for lvl, h in ((0, 0.05), (19, 0.24)):
        assert abs(np.abs(_block(ter, lvl, cols[TerrainType.DISCRETE])).max() - h) < 1e-5
    # rough: slope plus noise within +-5 cm
    r0 = _block(ter, 0, cols[TerrainType.ROUGH])
    assert 0.03 < np.abs(r0).max() <= 0.05 + 1e-6
    # flat spawn platform at every block centre
    assert all(abs(o[2]) < 1e-6 for o in ter.origins.reshape(-1, 3))


def test_rough_noise_grows_from_its_level_0_amplitude_to_its_top_one():
    cfg = TerrainCfg(num_levels=5, max_slope=0.0, rough_noise=(0.0, 0.05))  # no slope: the rough block is noise
    ter = Terrain(cfg)
    col = int(np.flatnonzero(ter.types == TerrainType.ROUGH)[0])
    amps = [np.abs(_block(ter, lvl, col)).max() for lvl in range(5)]
    assert amps[0] == 0.0
    for lvl in range(1, 5):  # uniform in +-amp, 6000 samples off the platform: the max is within 1 % of amp
        amp = 0.05 * lvl / 4
        assert 0.99 * amp < amps[lvl] <= amp + 1e-7


def test_the_default_recipe_walks_onto_a_flat_level_0():
    """The teacher tasks' terrain (``cfg.casbot.commanded_walking``): every column of level 0 is flat,
    and the top level has the paper's 24.95 cm steps, 24 cm obstacles and +-5 cm rough noise."""
    cfg = teacher_env_cfg().terrain
    assert (cfg.stair_height, cfg.obstacle_height, cfg.rough_noise) == ((0.0, 0.2495), (0.0, 0.24), (0.0, 0.05))
    ter = Terrain(cfg)
    assert all(np.abs(_block(ter, 0, j)).max() == 0.0 for j in range(cfg.num_terrains))
    cols = {TerrainType(int(v)): j for j, v in enumerate(ter.types)}
    top = cfg.num_levels - 1
    assert abs(np.abs(np.diff(_block(ter, top, cols[TerrainType.STAIRS_UP])[40])).max() - 0.2495) < 1e-5
    assert abs(np.abs(_block(ter, top, cols[TerrainType.DISCRETE])).max() - 0.24) < 1e-5
    # the paper's tables (the dataclass defaults, task casbot_teacher_paper) keep 5 cm from level 0 on
    assert paper_teacher_env_cfg().terrain.rough_noise == (0.05, 0.05)


def test_heightfield_in_mujoco_matches_torch_lookup():
    ter = Terrain(TerrainCfg(num_levels=3))
    m = build_model(casbot_se_cfg(), ter)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    tt = TorchTerrain(ter, "cpu")
    rng = np.random.default_rng(1)
    pts = rng.uniform([4, 4], [ter.size_x - 4, ter.size_y - 4], size=(100, 2))
    geomid = np.zeros(1, np.int32)
    ray = np.array(
        [10 - mujoco.mj_ray(m, d, np.array([x, y, 10.0]), np.array([0, 0, -1.0]), None, 1, -1, geomid) for x, y in pts]
    )
    lookup = tt.height_at(torch.as_tensor(pts, dtype=torch.float32)).numpy()
    err = np.abs(ray - lookup)
    assert np.median(err) < 1e-4 and np.percentile(err, 95) < 0.03


def test_heightfield_tiles_cover_the_grid_and_share_their_edges():
    ter = Terrain(TerrainCfg(num_levels=3, num_terrains=4))
    tiles = ter.mujoco_hfields()
    hs = ter.cfg.horizontal_scale
    ny, nx = ter.heights.shape
    covered = np.zeros((ny, nx), dtype=int)
    for data, size, pos, nrow, ncol in tiles:
        assert nrow * ncol == data.size and 0.0 <= data.min() and data.max() <= 1.0
        assert 2 * size[0] <= 2 * ter.cfg.hfield_tile_blocks * ter.cfg.block_size + 1e-6  # tile edge bound
        x0 = int(round((pos[0] - size[0]) / hs))
        y0 = int(round((pos[1] - size[1]) / hs))
        h = data.reshape(nrow, ncol) * size[2] + pos[2]
        assert np.allclose(h, ter.heights[y0 : y0 + nrow, x0 : x0 + ncol], atol=1e-5)
        covered[y0 : y0 + nrow, x0 : x0 + ncol] += 1
    assert covered.min() >= 1  # every sample is in a tile; shared edges are counted twice
    assert len(ter.mujoco_hfields()) > 1
    single = Terrain(TerrainCfg(num_levels=3, num_terrains=4, hfield_tile_blocks=0)).mujoco_hfields()
    assert len(single) == 1 and single[0][3:] == (ny, nx)


def test_no_physics_blowups_at_the_grid_edge_under_random_actions():
    """Robots at level 0 of the full 20-level grid sit ~76 m from the grid centre; with one
    heightfield MuJoCo-Warp's float32 collision there blew up ~0.5 % of world-steps under random
    actions (~30 worlds here). The tiled heightfield keeps every robot near its tile's frame."""
    import torch

    from cfg import teacher_env_cfg
    from envs.locomotion_env import CasbotLocomotionEnv

    cfg = teacher_env_cfg()
    cfg.num_envs, cfg.terrain.num_levels = 48, 20
    env = CasbotLocomotionEnv(cfg, "cpu")
    assert float(env.env_origins[:, 0].max()) < 10.0  # all at level 0
    g = torch.Generator().manual_seed(0)
    for _ in range(120):
        env.step(torch.randn(48, 12, generator=g))
    assert int(env.faults.count) <= 2, int(env.faults.count)
