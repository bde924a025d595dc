"""Kinematic Monte-Carlo of the terrain curriculum's demotion rules (docs/paper_mapping.md, "Terrain curriculum").

A robot that moves at a fraction ``f`` of its commanded planar velocity (and turns as commanded)
under the env's command sampling: each component uniform in its range, |v_xy| < 0.1 m/s zeroed,
resampled every 10 s, 20 s episodes, spawned at the block centre. Prints, per command range and
``f``, the share of episodes promoted (> 4 m from the centre) and demoted under legged_gym's rule
(distance < |last cmd_xy| x 10 s) and under ``commanded_path`` (distance < half the commanded
displacement). ``--heading``: heading commands, yaw rate = clip(0.5 x wrap(heading - yaw), +-range).

    python docs/scripts/curriculum_oracle.py            # yaw-rate commands (the default env)
    python docs/scripts/curriculum_oracle.py --heading  # CommandsCfg.heading_command = True
"""

import argparse
import math

import torch

N, T, DT, RESAMPLE_S, BLOCK = 100_000, 20.0, 0.02, 10.0, 8.0


def run(lin: float, yaw: float, f: float, heading: bool) -> tuple[float, float, float]:
    pos, path, th = torch.zeros(N, 2), torch.zeros(N, 2), torch.zeros(N)
    every = int(RESAMPLE_S / DT)
    for k in range(int(T / DT)):
        if k % every == 0:
            u = torch.rand(N, 3) * 2 - 1
            cmd = torch.stack([u[:, 0] * lin, u[:, 1] * lin, torch.zeros(N) if heading else u[:, 2] * yaw], -1)
            cmd[:, :2] *= (cmd[:, :2].norm(dim=1) >= 0.1)[:, None]
            target = u[:, 2] * math.pi
        if heading:
            err = torch.remainder(target - th + math.pi, 2 * math.pi) - math.pi
            cmd[:, 2] = (0.5 * err).clamp(-yaw, yaw)
        c, s = th.cos(), th.sin()
        w = torch.stack([c * cmd[:, 0] - s * cmd[:, 1], s * cmd[:, 0] + c * cmd[:, 1]], -1)
        path += DT * w
        pos += DT * f * w
        th += DT * cmd[:, 2]
    d = pos.norm(dim=1)
    up = d > BLOCK / 2
    legged_gym = (d < cmd[:, :2].norm(dim=1) * T * 0.5) & ~up
    commanded_path = (d < 0.5 * path.norm(dim=1)) & ~up
    return up.float().mean().item(), legged_gym.float().mean().item(), commanded_path.float().mean().item()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--heading", action="store_true", help="heading commands instead of yaw rates")
    heading = ap.parse_args().heading
    torch.manual_seed(0)
    fractions = (1.0, 0.7) if heading else (1.0, 0.7, 0.4)
    print("| command ranges (lin, yaw) | speed vs command | up | down, legged_gym rule | down, commanded_path rule |")
    print("|---|---|---|---|---|")
    for lin, yaw in [(0.5, 0.5), (1.0, 1.0), (1.5, 1.0)]:
        for f in fractions:
            up, lg, cp = run(lin, yaw, f, heading)
            print(f"| {lin} m/s, {yaw} rad/s | {f:.0%} | {up:.2f} | {lg:.2f} | {cp:.2f} |")


if __name__ == "__main__":
    main()
