"""The sim2sim report: per command segment the speeds, over the run the falls and the walker's health.

Both sides (native MuJoCo and the training env) record the same per-step quantities with
:class:`RolloutRecorder`; the health numbers are ``envs.mdp.metrics.health`` over all kept steps
(torques within 1 % of their limit, foot contact forces over body weight, action rate, speed
along the command, yaw rate against its command). A step counts when its robot did not fall in it and it lies at least
``warmup_s`` after the start of its command segment.
"""

from __future__ import annotations

import numpy as np

from deploy.commands import CommandSchedule

FIELDS = (
    ("forward_speed", "forward speed [m/s]", "{:+.3f}"),
    ("lateral_speed", "lateral speed [m/s]", "{:+.3f}"),
    ("yaw_rate", "yaw rate [rad/s]", "{:+.3f}"),
    ("falls", "falls", "{:d}"),
    ("foot_force_p90_bw", "p90 foot force / body weight", "{:.2f}"),
    ("torque_at_limit", "torques at their limit [share]", "{:.4f}"),
    ("action_rate", "action rate [units/step]", "{:.3f}"),
)
"""Report rows: key, label, format."""


class RolloutRecorder:
    """Per control step, for ``N`` robots: command, base velocity, foot forces, torques, actions, falls."""

    def __init__(self, torque_limit: np.ndarray, contact_threshold: float, warmup_s: float):
        self.torque_limit = np.asarray(torque_limit, dtype=np.float64)
        self.contact_threshold = contact_threshold
        self.warmup_s = warmup_s
        self.rows: dict[str, list] = {
            k: [] for k in ("t", "cmd", "v", "w", "feet", "tau", "act", "last", "weight", "fell", "valid")
        }

    def add(self, t, cmd, v, w, feet, tau, act, last, weight, fell, valid) -> None:
        """One control step starting at ``t`` [s]: ``cmd (3,)``, base-frame linear and angular velocity
        ``v, w (N, 3)``, foot touch forces ``feet (N, F)`` [N], joint torques ``tau (N, J)`` [Nm], the
        actions sent and the ones before ``act, last (N, J)``, body weight ``(N,)`` [N], ``fell (N,)``
        falls in this step and ``valid (N,)`` steps whose state is the robot's own (not a respawn)."""
        for k, x in zip(self.rows, (t, cmd, v, w, feet, tau, act, last, weight, fell, valid), strict=True):
            self.rows[k].append(np.array(x, dtype=np.float64, copy=True))

    def report(self, schedule: CommandSchedule) -> dict:
        """``{"segments": [...], "falls", "foot_force_p50_bw", "foot_force_p90_bw", "torque_at_limit",
        "action_rate", "speed_ratio", "yaw_ratio", "forward_speed", "lateral_speed", "yaw_rate", "steps"}``; the
        speeds at the top level are those of the first segment."""
        import torch

        from envs.mdp.metrics import health

        r = {k: np.stack(v) for k, v in self.rows.items()}  # (T, ...) each, robots on axis 1
        t = r["t"]
        keep_t = np.zeros(len(t), dtype=bool)
        segments = []
        for s in schedule.segments:
            in_seg = (t >= s.start + self.warmup_s - 1e-9) & (t < s.end - 1e-9)
            keep_t |= in_seg
            m = in_seg[:, None] & (r["valid"] > 0)
            n = int(m.sum())
            mean = lambda x: float(x[m].mean()) if n else float("nan")  # noqa: E731
            segments.append(
                {
                    "start": s.start,
                    "end": s.end,
                    "command": list(s.command),
                    "forward_speed": mean(r["v"][..., 0]),
                    "lateral_speed": mean(r["v"][..., 1]),
                    "yaw_rate": mean(r["w"][..., 2]),
                    "steps": n,
                }
            )
        keep = keep_t[:, None] & (r["valid"] > 0)  # (T, N)
        as_t = lambda x: torch.as_tensor(x[keep])  # noqa: E731  (kept robot-steps, M rows)
        cmd = as_t(np.broadcast_to(r["cmd"][:, None, :], keep.shape + (3,)))  # (M, 3) vx, vy, yaw rate
        feet = as_t(r["feet"])
        at_limit, p50, p90, rate, ratio, yaw_ratio = health(
            as_t(r["tau"]),
            torch.as_tensor(self.torque_limit)[None],
            feet,
            feet > self.contact_threshold,
            as_t(r["weight"]),
            as_t(r["act"]),
            as_t(r["last"]),
            cmd[:, :2],
            as_t(r["v"][..., :2]),
            cmd[:, 2],
            as_t(r["w"][..., 2]),
        ).tolist()
        first = segments[0]
        return {
            "seconds": schedule.seconds,
            "robots": int(keep.shape[1]),
            "steps": int(keep.sum()),
            "command": first["command"],
            "forward_speed": first["forward_speed"],
            "lateral_speed": first["lateral_speed"],
            "yaw_rate": first["yaw_rate"],
            "falls": int(r["fell"].sum()),
            "foot_force_p50_bw": p50,
            "foot_force_p90_bw": p90,
            "torque_at_limit": at_limit,
            "action_rate": rate,
            "speed_ratio": ratio,
            "yaw_ratio": yaw_ratio,
            "segments": segments,
        }


def format_report(native: dict, training: dict | None) -> str:
    """The two sides as a table (native MuJoCo, training env, native minus training), per segment
    for the speeds."""
    head = f"{'':34s}{'native MuJoCo':>15s}" + (f"{'training env':>15s}{'gap':>10s}" if training else "")
    lines = [head]

    def row(label: str, fmt: str, a, b) -> str:
        s = f"{label:34s}{fmt.format(a):>15s}"
        if training is not None:
            gap = f"{a - b:+d}" if isinstance(a, int) else f"{a - b:+.3f}"
            s += f"{fmt.format(b):>15s}{gap:>10s}"
        return s

    for i, seg in enumerate(native["segments"]):
        c = seg["command"]
        lines.append(f"command {c[0]:+.2f} {c[1]:+.2f} {c[2]:+.2f} from {seg['start']:.1f} s to {seg['end']:.1f} s")
        other = training["segments"][i] if training else {}
        for key, label, fmt in FIELDS[:3]:
            lines.append(row("  " + label, fmt, seg[key], other.get(key)))
    lines.append("whole run")
    for key, label, fmt in FIELDS[3:]:
        lines.append(row("  " + label, fmt, native[key], training[key] if training else None))
    return "\n".join(lines)
