"""Drop test of the restitution row: rebound / impact speed of a sphere under each solref mapping.

A 4 kg sphere (5 cm radius) hits a plane at ``--speeds`` m/s with no gravity; both geoms carry the
``solref`` that ``envs.mdp.randomization.restitution_solref`` gives the table's restitution e, at
the robot MJCF's timestep, integrator, cone and solver iterations. Printed per e: the damping
ratio and the rebound ratio with the damping ratio alone at the MJCF's time constant
(``restitution_keeps_stiffness=false``) and with the nominal stiffness kept (the default).

    python docs/scripts/restitution_bounce.py                 # MuJoCo C
    python docs/scripts/restitution_bounce.py --warp          # mujoco-warp (the env's physics)
"""

from __future__ import annotations

import argparse
import functools


@functools.cache
def _robot_opt():
    """The robot MJCF's ``mjOption`` (compiled once)."""
    import mujoco

    from envs.robots.casbot_se import ROBOT_XML

    return mujoco.MjModel.from_xml_path(str(ROBOT_XML)).opt


def rebound(solref: tuple[float, float], v0: float, warp: bool = False) -> float:
    """Rebound speed / impact speed ``v0`` of the sphere on the plane, both geoms with ``solref``."""
    import mujoco

    robot_opt = _robot_opt()
    tc, dr = solref
    xml = (
        f"<mujoco><worldbody><geom type='plane' size='5 5 .1' solref='{tc} {dr}'/>"
        f"<body pos='0 0 0.06'><freejoint/><geom type='sphere' size='0.05' mass='4' solref='{tc} {dr}'/></body>"
        "</worldbody></mujoco>"
    )
    m = mujoco.MjModel.from_xml_string(xml)
    for k in ("timestep", "integrator", "cone", "iterations", "ls_iterations"):
        setattr(m.opt, k, getattr(robot_opt, k))
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    d.qvel[2] = -v0
    if warp:
        import mujoco_warp as mjw

        mujoco.mj_forward(m, d)
        wm, wd = mjw.put_model(m), mjw.put_data(m, d)
    for i in range(400):
        if warp:
            mjw.step(wm, wd)
            vz, ncon = float(wd.qvel.numpy()[0, 2]), int(wd.nacon.numpy()[0])
        else:
            mujoco.mj_step(m, d)
            vz, ncon = float(d.qvel[2]), d.ncon
        if i > 2 and ncon == 0 and vz > 0:
            return vz / v0
    raise RuntimeError(f"no rebound within 400 steps (solref {solref}, {v0} m/s)")


def main() -> None:
    import torch

    from envs.mdp.randomization import restitution_solref

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--restitution", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.4])
    p.add_argument("--speeds", type=float, nargs="+", default=[0.3, 1.0])
    p.add_argument("--timeconst", type=float, default=0.02, help="the MJCF's contact time constant [s]")
    p.add_argument("--warp", action="store_true", help="step mujoco-warp instead of MuJoCo C")
    a = p.parse_args()
    speeds = " / ".join(f"{v:g}" for v in a.speeds)
    print(f"| table e | damping ratio | damping ratio alone, {speeds} m/s | stiffness kept, {speeds} m/s |")
    print("|---|---|---|---|")
    tc0 = torch.tensor(a.timeconst)
    for e in a.restitution:
        cols = []
        for keep in (False, True):
            tc, dr = (float(x) for x in restitution_solref(torch.tensor(e), tc0, keep_stiffness=keep))
            cols.append(" / ".join(f"{rebound((tc, dr), v, a.warp):.3f}" for v in a.speeds))
        print(f"| {e:g} | {dr:.3f} | {cols[0]} | {cols[1]} |")


if __name__ == "__main__":
    main()
