"""Footholds before falls, per terrain type (documented in docs/diagnostics.md).

The rollout is evaluate.py's (``evaluate_rollout``'s placement, commands and respawns, the run's
training-time randomization and noise), with the 6 terrain types of ``--split_types``. At the start
of every control step each loaded foot (touch force above ``--stance_n``) is classed by which of
its 4 sole spheres (``resources/robots/casbot_se.xml``: a toe pair at x = +0.13 m, a heel pair at
x = -0.08 m, radius 0.02 m) have ground right below them: a sphere whose bottom is more than
``--tol`` above the terrain height under its centre stands over a drop or on a stair edge's ramp.

    full       all 4 spheres on the ground
    heel_only  a toe sphere over a drop (the foot overhangs forward)
    toe_only   a heel sphere over a drop (the foot overhangs backward)
    both       spheres of both pairs over a drop (e.g. a foot turned across an edge)

Per type it prints the share of loaded foot-steps in each class over the whole rollout, and the
share in the ``--window`` seconds before each fall (the falling robot's loaded feet only), so a
class that precedes falls shows up as a larger share there.

The sphere positions are MuJoCo's ``geom_xpos`` after the control step, i.e. from the kinematics of
its last physics substep, computed before that substep's integration: one substep (5 ms) behind
the state, far under a foot-step. A robot respawned at the end of a step is recorded once more in
the pose it fell in (the env does not recompute kinematics on reset); those are about one
foot-step in a thousand and never lie in a window before a fall of the same episode.

    python docs/scripts/footholds.py resources/teachers/casbot_teacher --levels 0 2 4 6
"""

from __future__ import annotations

import argparse
import sys

CLASSES = ("full", "heel_only", "toe_only", "both")
SOLE_GEOMS = tuple(f"{side}_foot_col{k}" for side in ("left", "right") for k in range(4))
"""The 8 sole spheres, per foot toe, toe, heel, heel (the model's order)."""
SPHERE_RADIUS = 0.02


def foothold_class(clearance):
    """Class index (into ``CLASSES``) ``(...)`` of feet from their spheres' clearance ``(..., 4)``
    [m] (sphere bottom above the terrain below its centre; toe, toe, heel, heel) against a
    tolerance already subtracted: a sphere with clearance above 0 is over a drop."""
    toe_off = (clearance[..., :2] > 0).any(-1)
    heel_off = (clearance[..., 2:] > 0).any(-1)
    return toe_off.long() * 1 + heel_off.long() * 2  # 0 full, 1 heel_only, 2 toe_only, 3 both


def window_before(falls, w: int, lead: int = 0):
    """``(T, N)`` bool: step ``s`` lies in the ``w`` steps ``t - lead - w + 1 .. t - lead`` of some
    fall in a step ``t`` (``falls (T, N)``, step t fell). Those of them before an earlier fall of the
    same robot (the episode before its respawn) lie in that fall's own window, so the union is the
    right mask as long as ``lead`` is 0; with a lead, a window may reach back past a respawn into
    the episode before (rare: falls of one robot less than ``lead + w`` steps apart)."""
    before = falls.new_zeros(falls.shape)
    for k in range(lead, min(lead + w, falls.shape[0])):  # w shifted copies of the fall mask
        before[: falls.shape[0] - k] |= falls[k:]
    return before


def footholds_before_falls(
    env,
    policy,
    steps: int,
    levels: list[int],
    command_range: float,
    stance_n: float,
    tol: float,
    window_s: float,
    lead_s: float = 0.0,
) -> dict:
    """``{type: {"all": [count per class], "before_falls": [count per class], "falls": n}}`` of
    loaded foot-steps in evaluate.py's rollout on the 6 split types."""
    import torch
    import warp as wp

    from envs.terrain import SPLIT_GROUPS
    from runs.evaluation import eval_placement, evaluate_rollout

    geom_ids = torch.tensor([env.sim.mjm.geom(g).id for g in SOLE_GEOMS], device=env.device)
    geom_xpos = wp.to_torch(env.sim.d.geom_xpos)  # (N, ngeom, 3), updated in place by every step
    classes, loaded, fell_before = [], [], []

    def recording(obs):  # the footholds the step about to be taken starts from, and the last step's falls
        p = geom_xpos[:, geom_ids].reshape(env.num_envs, 2, 4, 3)
        clearance = p[..., 2] - SPHERE_RADIUS - env.tterrain.height_at(p[..., :2]) - tol
        classes.append(foothold_class(clearance))  # (N, 2)
        loaded.append(env.foot_forces > stance_n)  # (N, 2)
        fell_before.append(env.terminated.clone())
        return policy(obs)

    _, _, group, names = eval_placement(env, levels, SPLIT_GROUPS)
    evaluate_rollout(env, recording, steps, levels, command_range, SPLIT_GROUPS)
    falls = torch.stack(fell_before[1:] + [env.terminated.clone()])  # (T, N): step t fell
    cls, load = torch.stack(classes), torch.stack(loaded)  # (T, N, 2)
    before = window_before(falls, max(1, int(round(window_s / env.dt))), int(round(lead_s / env.dt)))
    out = {}
    for g, name in enumerate(names):
        m = (group == g)[None, :, None].expand_as(load) & load
        mb = m & before[..., None]
        out[name] = {
            "all": [int((m & (cls == c)).sum()) for c in range(len(CLASSES))],
            "before_falls": [int((mb & (cls == c)).sum()) for c in range(len(CLASSES))],
            "falls": int(falls[:, group == g].sum()),
        }
    return out


def main(argv=None) -> int:
    from runs.diagnostics import add_rollout_args, rollout_from_args

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_rollout_args(p)
    p.add_argument("--stance_n", type=float, default=100.0, help="touch force [N] above which a foot is loaded")
    p.add_argument("--tol", type=float, default=0.01, help="clearance [m] above which a sphere is over a drop")
    p.add_argument("--window", type=float, default=0.5, help="seconds before a fall that count as before it")
    p.add_argument("--lead", type=float, default=0.0, help="seconds right before a fall left out of the window")
    loaded = rollout_from_args(p, argv)
    if loaded is None:
        return 2
    a, env, policy = loaded
    table = footholds_before_falls(env, policy, a.steps, a.levels, a.command_range, a.stance_n, a.tol, a.window, a.lead)
    print(f"{a.run}, levels {a.levels}: share of loaded foot-steps per foothold ({' / '.join(CLASSES)})")
    span = f"{a.lead + a.window:.1f}-{a.lead:.1f} s" if a.lead else f"{a.window:.1f} s"
    print(f"{'type':12s} | {'whole rollout':31s} | {span} before a fall (falls)")
    for name, row in table.items():
        cells = []
        for key in ("all", "before_falls"):
            n = sum(row[key])
            cells.append(" / ".join(f"{c / n:.2f}" for c in row[key]) if n else "n/a".ljust(23))
        print(f"{name:12s} | {cells[0]:31s} | {cells[1]} ({row['falls']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
