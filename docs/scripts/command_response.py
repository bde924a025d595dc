"""How a trained policy responds to held velocity commands: forward speed, yaw rate, chatter.

Behind the held-command tables of docs/results.md; documented in docs/diagnostics.md.

For each command (vx, vy, yaw rate), ``--num_envs`` robots at ``--level`` of the curriculum terrain run
the deterministic policy for ``--steps`` control steps. The first ``--warmup`` steps are skipped, and
the command is held (no resampling). Printed per command: the mean base-frame forward speed and the
mean yaw rate. The spread of the per-robot mean yaw rates and the high-frequency yaw-rate RMS
(deviation from each robot's own mean) are printed too, with the share of that deviation's power
above 5 Hz and the mean |a_t - a_(t-1)| of the policy's actions per control step (chatter: the PD
target moves by ``action_scale`` times that every step). Last, the yaw-tracking kernel
``exp(-w (omega_z - cmd_yaw)^2)`` averaged as played, and with each robot's mean yaw rate moved onto
the command while its wobble is kept: their difference is what turning as commanded would earn.
The same pair on the yaw rate's exponential moving average (time constant ``--yaw_filter_s``,
0.25 s, the default recipe's ``tracking_ang_vel.params.filter_s``) shows what a filtered yaw term
pays.

    python docs/scripts/command_response.py resources/teachers/casbot_teacher
    python docs/scripts/command_response.py RUN --set env.randomization.lag_step_s=0.005   # lags as 5 ms steps
    python docs/scripts/command_response.py RUN --forward 0.25 0.5 0.75 1.0   # a forward-speed sweep
    python docs/scripts/command_response.py RUN --forward 1.0 --mirrored      # its mirror image: turns the other way?
    python docs/scripts/command_response.py RUN --forward 1.0 --symmetrized   # mean of the two: cannot turn

    python docs/scripts/command_response.py RUN --command -0.5 0 0 --command 0 0.5 0   # backward, sideways

Per command it also prints the range of the per-robot mean forward speeds and the resets (falls and
time-outs) during the rollout, and for a planar command the mean lateral speed, the share of the
command the mean body velocity covers along it and the mean of ``tracking_lin_vel``'s kernel (the
share of its largest the term pays). For a TMP student it adds the auxiliary head's estimate of the forward
speed (read from the actor's first layer at every kept step) against the true speed: the mean of
both, the per-step RMS error and their correlation.
"""

import math

from runs.diagnostics import add_held_commands, held_commands, held_parser, load_held

COMMANDS = ([0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, -0.5])


def main() -> None:
    import torch

    p = held_parser(__doc__, steps=400)
    p.add_argument("--yaw_filter_s", type=float, default=0.25, help="time constant of the filtered yaw rate [s]")
    add_held_commands(p)
    a = p.parse_args()
    for cmd in held_commands(a, COMMANDS):
        env, policy, runner = load_held(a, cmd, with_runner=True)
        v0 = env.layout.aux["base_lin_vel"][0]  # the forward speed in the aux targets
        aux = getattr(runner.alg, "aux_head", None)  # TMP students only
        if aux is not None:
            aux.eval()
        obs = env.get_observations()
        wz, vx, vy, vz, acts, aux_vx, resets = [], [], [], [], [], [], 0
        for t in range(a.steps):
            with torch.inference_mode():
                if aux is not None and t >= a.warmup:  # the estimate at this step's state, before it
                    aux_vx.append(aux(obs)[:, v0] / env.cfg.observations.lin_vel_scale)
                act = policy(obs)
                obs, _, dones, _ = env.step(act)
            resets += int(dones.sum())
            if t >= a.warmup:
                wz.append(env.base_ang_vel[:, 2].clone())
                vx.append(env.base_lin_vel[:, 0].clone())
                vy.append(env.base_lin_vel[:, 1].clone())
                vz.append(env.base_lin_vel[:, 2].clone())
                acts.append(act.clone())
        wz, vx, vy, vz = torch.stack(wz), torch.stack(vx), torch.stack(vy), torch.stack(vz)  # (T, N) each
        acts = torch.stack(acts)  # (T, N, 12)
        dev = wz - wz.mean(0)
        hf = float(dev.square().mean().sqrt())
        power = torch.fft.rfft(dev, dim=0).abs().square().mean(1)[1:]  # (T//2,), the mean left out
        freq = torch.fft.rfftfreq(dev.shape[0], d=env.dt)[1:]
        above5 = float(power[freq >= 5.0].sum() / power.sum().clamp(min=1e-12))
        chatter = float((acts[1:] - acts[:-1]).abs().mean())
        # the yaw-tracking kernel exp(-w e^2) as played, and with each robot's mean yaw rate moved onto
        # the command (its wobble kept): the difference is all that turning as commanded would earn
        kw = env.cfg.rewards.tracking_ang_vel.params.get("w", 5.0)
        k_now = float(torch.exp(-kw * (wz - cmd[2]).square()).mean())
        k_on = float(torch.exp(-kw * dev.square()).mean())
        # the same on the yaw rate's moving average (time constant --yaw_filter_s), as the reward's
        # filter_s switch sees it; started at the first kept step and read after one time constant
        alpha, ema, wz_f = min(1.0, env.dt / a.yaw_filter_s), wz[0].clone(), []
        for t in range(wz.shape[0]):
            ema.lerp_(wz[t], alpha)
            wz_f.append(ema.clone())
        wz_f = torch.stack(wz_f)[round(a.yaw_filter_s / env.dt) :]
        kf_now = float(torch.exp(-kw * (wz_f - cmd[2]).square()).mean())
        kf_on = float(torch.exp(-kw * (wz_f - wz_f.mean(0)).square()).mean())
        lo, hi = float(vx.mean(0).min()), float(vx.mean(0).max())  # per-robot mean forward speeds
        est, planar = "", math.hypot(cmd[0], cmd[1])
        if planar > 0:  # the mean body velocity's component along the planar command, over the command
            along = (float(vx.mean()) * cmd[0] + float(vy.mean()) * cmd[1]) / planar**2
            # tracking_lin_vel's kernel per step (envs.mdp.rewards; v_z in it unless planar): the share
            # of its largest the term pays
            params = env.cfg.rewards.tracking_lin_vel.params
            err = (vx - cmd[0]).square() + (vy - cmd[1]).square() + (0 if params.get("planar") else vz.square())
            k_lin = float(torch.exp(-params.get("w", 5.0) * err).mean())
            est += f"; vy {float(vy.mean()):+.3f} m/s, {along:.2f} of the command along it, lin kernel {k_lin:.3f}"
        if aux_vx:  # vx[t] is read after step t: the speed at step t's state is vx[t - 1]
            e, v = torch.stack(aux_vx)[1:], vx[:-1]
            rms = float((e - v).square().mean().sqrt())
            corr = float(torch.corrcoef(torch.stack([e.flatten(), v.flatten()]))[0, 1])
            est = f"; aux-head vx estimate {float(e.mean()):+.3f} (true {float(v.mean()):+.3f}, "
            est += f"rms error {rms:.3f}, corr {corr:.2f})"
        print(
            f"cmd {cmd}: vx {float(vx.mean()):+.3f} m/s (robots {lo:+.2f}..{hi:+.2f}, "
            f"{resets} resets); yaw rate {float(wz.mean()):+.3f} rad/s "
            f"(per-robot sd {float(wz.mean(0).std()):.3f}, high-freq rms {hf:.3f}, {above5:.2f} of its power "
            f"above 5 Hz); |delta a| per step {chatter:.3f}; yaw kernel {k_now:.3f}, {k_on:.3f} on the command "
            f"(filtered yaw rate: {kf_now:.3f}, {kf_on:.3f}){est}",
            flush=True,
        )


if __name__ == "__main__":
    main()
