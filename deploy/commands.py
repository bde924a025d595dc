"""Velocity-command schedules and scripted pushes for a sim2sim run (both sides follow the same ones)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deploy.spec import DeployError


@dataclass(frozen=True)
class Segment:
    """Command ``(vx [m/s], vy [m/s], yaw rate [rad/s])`` held from ``start`` [s] to ``end`` [s]."""

    start: float
    end: float
    command: tuple[float, float, float]


class CommandSchedule:
    """Piecewise-constant commands over ``[0, seconds)``."""

    def __init__(self, entries: list[tuple[float, tuple[float, float, float]]], seconds: float):
        if not entries or entries[0][0] != 0.0:
            raise DeployError("the command schedule must start at 0 s")
        times = [t for t, _ in entries]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise DeployError(f"the command schedule's times must increase, got {times}")
        if times[-1] >= seconds:
            raise DeployError(f"the command schedule has a command at {times[-1]} s, past the run's {seconds} s")
        ends = times[1:] + [seconds]
        self.segments = [Segment(t, e, c) for (t, c), e in zip(entries, ends, strict=True)]
        self.seconds = seconds

    @classmethod
    def held(cls, command: tuple[float, float, float], seconds: float) -> CommandSchedule:
        return cls([(0.0, tuple(float(v) for v in command))], seconds)

    @classmethod
    def parse(cls, text: str, seconds: float | None) -> CommandSchedule:
        """``"T VX VY YAW; T VX VY YAW ..."`` (commas or spaces; ``;`` or new lines between entries;
        ``#`` starts a comment), or the path of a file holding that. Each command holds from its
        time ``T`` [s] to the next one; the run lasts ``seconds`` (default: the last time + 5 s)."""
        if "\n" not in text and Path(text).is_file():
            text = Path(text).read_text()
        entries = []
        for raw in text.replace(";", "\n").splitlines():
            line = raw.split("#", 1)[0].replace(",", " ").strip()
            if not line:
                continue
            try:
                t, vx, vy, yaw = (float(v) for v in line.split())
            except ValueError as e:
                raise DeployError(
                    f"command schedule entry {raw.strip()!r}: expected 'T VX VY YAW' (or a file of such lines)"
                ) from e
            entries.append((t, (vx, vy, yaw)))
        if not entries:
            raise DeployError("the command schedule is empty")
        return cls(entries, seconds if seconds is not None else entries[-1][0] + 5.0)

    def __call__(self, t: float) -> np.ndarray:
        """The command ``(3,)`` at time ``t`` [s]."""
        for s in reversed(self.segments):
            if t >= s.start:
                return np.array(s.command)
        return np.array(self.segments[0].command)


class PushSchedule:
    """A horizontal push every ``interval_s``: a base velocity change uniform in ``[-vel, vel]`` per
    axis (seeded), applied as the force ``mass dv / duration_s`` for ``duration_s`` (as in training)."""

    def __init__(self, interval_s: float, vel: float, seconds: float, seed: int = 0, duration_s: float = 0.1):
        if not interval_s > duration_s or vel < 0:
            raise DeployError(
                f"pushes need an interval above {duration_s} s and a velocity >= 0, got {interval_s}, {vel}"
            )
        rng = np.random.default_rng(seed)
        self.starts = np.arange(interval_s, seconds, interval_s)
        self.dv = rng.uniform(-vel, vel, size=(len(self.starts), 2))
        self.duration_s = duration_s

    def wrench(self, t: float, mass: float, heading: float = 0.0) -> np.ndarray:
        """World force and torque on the base ``(6,)`` during the control step starting at ``t`` [s].

        The velocity changes are drawn in the frame of the robot's starting ``heading`` [rad], so
        robots that start facing different ways get the same pushes relative to their start."""
        out = np.zeros(6)
        k = np.flatnonzero((self.starts <= t + 1e-9) & (t < self.starts + self.duration_s - 1e-9))
        if k.size:
            c, s = np.cos(heading), np.sin(heading)
            dx, dy = self.dv[k[0]]
            out[0:2] = mass * np.array([c * dx - s * dy, s * dx + c * dy]) / self.duration_s
        return out


@dataclass(frozen=True)
class CommandRange:
    """The widest commands a policy met in training: ``-backward <= vx <= forward``,
    ``|vy| <= lateral`` [m/s], ``|yaw rate| <= yaw`` [rad/s]."""

    forward: float
    backward: float
    lateral: float
    yaw: float

    @classmethod
    def from_env_state(cls, state: dict | None) -> CommandRange | None:
        """The ranges a checkpoint's command curriculum had reached (its ``env_state``:
        ``cmd_forward_range``, ``cmd_lin_range`` for backward and lateral, ``cmd_yaw_range``; 0-d
        tensors or numbers, rounded to 0.1 mm/s; a state of the ``"all"`` rule without
        ``cmd_forward_range`` has its forward range in ``cmd_lin_range``), None where the state does
        not hold them."""
        try:
            lin, yaw = round(float(state["cmd_lin_range"]), 4), round(float(state["cmd_yaw_range"]), 4)
            fwd = round(float(state.get("cmd_forward_range", state["cmd_lin_range"])), 4)
        except (AttributeError, KeyError, TypeError, ValueError):
            return None
        return cls(fwd, lin, lin, yaw)

    @classmethod
    def from_training(cls, training: dict) -> CommandRange | None:
        """The range of ``policy.json``'s ``training`` section: the checkpoint's reached ranges
        (``command_ranges``, written by the export) where recorded, else :meth:`from_training_env`
        of its env config (the widest the curriculum could reach)."""
        rec = training.get("command_ranges") if isinstance(training, dict) else None
        if isinstance(rec, dict):
            try:
                return cls(*(float(rec[k]) for k in ("forward", "backward", "lateral", "yaw")))
            except (KeyError, TypeError, ValueError):
                pass
        return cls.from_training_env(training.get("env", {}) if isinstance(training, dict) else {})

    @classmethod
    def from_training_env(cls, env: dict) -> CommandRange | None:
        """The range of a recorded env config (``policy.json`` ``training.env``): the widest
        commands training draws, the command curriculum's limits (``lin_vel_limit``,
        ``yaw_limit``; the initial ranges where wider) on the axes it widens (all of them under
        ``"all"`` and ``"forward_first"``, the forward speed alone under ``curriculum_axes =
        "forward"``) and the initial ranges elsewhere. (The exported record is the rollout env's,
        with the curriculum switched off, so the limits are read whatever its ``curriculum``.) None
        where the record does not say."""
        c = env.get("commands") if isinstance(env, dict) else None
        if not isinstance(c, dict):
            return None
        try:
            lin0, yaw0 = float(c["init_lin_vel"]), float(c["init_yaw"])
            lin, yaw = max(lin0, float(c["lin_vel_limit"])), max(yaw0, float(c["yaw_limit"]))
            if c.get("curriculum_axes", "all") == "forward":
                return cls(lin, lin0, lin0, yaw0)
            return cls(lin, lin, lin, yaw)
        except (KeyError, TypeError, ValueError):
            return None

    def outside(self, command: tuple[float, float, float]) -> list[str]:
        """The components of ``command`` beyond the range, as ``"vx 99 beyond 1.5"`` strings."""
        vx, vy, yaw = (float(v) for v in command)
        out = []
        if vx > self.forward:
            out.append(f"vx {vx:g} beyond {self.forward:g} (forward)")
        if vx < -self.backward:
            out.append(f"vx {vx:g} beyond -{self.backward:g} (backward)")
        if abs(vy) > self.lateral:
            out.append(f"vy {vy:g} beyond +-{self.lateral:g}")
        if abs(yaw) > self.yaw:
            out.append(f"yaw rate {yaw:g} beyond +-{self.yaw:g}")
        return out


def range_warnings(schedule: CommandSchedule, trained: CommandRange | None) -> list[str]:
    """One ``warning:`` line per command of ``schedule`` outside the ``trained`` range (none where
    the range is unknown)."""
    if trained is None:
        return []
    lines = []
    for s in schedule.segments:
        bad = trained.outside(s.command)
        if bad:
            c = " ".join(f"{v:g}" for v in s.command)
            lines.append(
                f"warning: command {c} (from {s.start:g} s) lies outside the range the policy was trained on "
                f"(-{trained.backward:g} <= vx <= {trained.forward:g} m/s, |vy| <= {trained.lateral:g} m/s, "
                f"|yaw rate| <= {trained.yaw:g} rad/s): {', '.join(bad)}"
            )
    return lines
