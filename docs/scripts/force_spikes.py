"""Foot-force spikes: which steps read a huge touch force, and the contacts behind the largest.

Rolls out a run's deterministic policy under one held command (``fixed_command``) and lists every
control step in which a foot's touch sensor reads more than ``--above`` N: the world, the force,
the base speed before and after the step, and whether the world was reset. For the first step
above ``--detail`` N it prints that world's contacts: the geom pair, the penetration, the contact
normal and the normal force (the sum of the pyramid rows of ``efc.force``).

    python docs/scripts/force_spikes.py resources/teachers/casbot_teacher --seed 1
"""

import fixed_command


def main() -> None:
    import mujoco
    import numpy as np
    import torch

    p = fixed_command.parser(__doc__, steps=250)
    p.add_argument("--command", type=float, nargs=3, default=[0.5, 0.0, 0.0])
    p.add_argument("--above", type=float, default=20000.0)
    p.add_argument("--detail", type=float, default=100000.0)
    a = p.parse_args()
    env, policy = fixed_command.load(a, a.command)
    names = {i: mujoco.mj_id2name(env.mjm, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(env.mjm.ngeom)}
    d, obs, detailed = env.sim.d, env.get_observations(), False
    faults0 = int(env.fault_count)
    print("step world force[N] |v| before -> after [m/s] reset")
    for t in range(a.steps):
        before = torch.linalg.vector_norm(env.base_lin_vel, dim=1)
        with torch.inference_mode():
            obs, _, dones, _ = env.step(policy(obs))
        after = torch.linalg.vector_norm(env.base_lin_vel, dim=1)
        f = env.foot_forces.max(dim=1).values
        for w in torch.nonzero(f > a.above).flatten().tolist():
            print(f"{t:4d} {w:5d} {float(f[w]):10.0f} {float(before[w]):.2f} -> {float(after[w]):.2f} {bool(dones[w])}")
            if detailed or float(f[w]) <= a.detail:
                continue
            detailed = True
            n = int(d.nacon.numpy()[0])
            c = d.contact
            world, geom, dist = c.worldid.numpy()[:n], c.geom.numpy()[:n], c.dist.numpy()[:n]
            frame, adr, dim = c.frame.numpy()[:n], c.efc_address.numpy()[:n], c.dim.numpy()[:n]
            force = d.efc.force.numpy()  # (nworld, njmax)
            print(f"     contacts of world {w} (pyramidal cone: 2 (dim - 1) rows each):")
            for i in np.nonzero(world == w)[0]:
                rows = force[w, adr[i, 0] : adr[i, 0] + 2 * (dim[i] - 1)]
                print(
                    f"       {names[geom[i][0]]} - {names[geom[i][1]]}: dist {dist[i]:+.4f} m, "
                    f"normal {np.round(frame[i][0], 3)}, normal force {rows.sum():.0f} N"
                )
    print(f"faults during the rollout: {int(env.fault_count) - faults0}")


if __name__ == "__main__":
    main()
