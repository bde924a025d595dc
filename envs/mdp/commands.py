"""Velocity commands of N worlds: sampling, heading mode and the command curriculum.

``VelocityCommands`` owns every tensor of the command side (the commands themselves, the
heading targets, which worlds stand or walk straight ahead, the curriculum's ranges and its
decision window) and updates them with masked tensor ops: no host syncs, so the env's step stays
one CUDA graph. The env calls it at three points of a step:

- ``resample(mask)`` on reset and on the resampling timer (``due``),
- ``update_heading(yaw)`` every step in heading mode,
- ``update_curriculum(mask, per_sec, max_per_s)`` on reset, with the gating reward term's
  per-second episode means (``CommandsCfg.curriculum_term``).

Ranges (scalars, 0-d tensors): ``lin_range`` bounds |vy| and the backward speed, ``forward_range``
the forward speed (equal to ``lin_range`` under ``curriculum_axes == "all"``), ``yaw_range`` the
yaw rate.
"""

from __future__ import annotations

import math

import torch

from envs.config import CommandsCfg

CURRICULUM_AXES = ("all", "forward", "forward_first")

UNIFORM, STANDING, FORWARD = 0, 1, 2
"""What a world's current command is (``VelocityCommands.kind``): drawn uniformly from the ranges,
standing still, or straight ahead (``standing_share``, ``forward_share``)."""


def check_commands_cfg(cc: CommandsCfg) -> None:
    """One ``ValueError`` naming the first field of ``cc`` outside its valid range."""
    if cc.curriculum_axes not in CURRICULUM_AXES:
        raise ValueError(f"commands.curriculum_axes must be one of {CURRICULUM_AXES}, got {cc.curriculum_axes!r}")
    for name in (
        "lin_vel_limit",
        "yaw_limit",
        "init_lin_vel",
        "init_yaw",
        "curriculum_step",
        "zero_below",
        "forward_min",
    ):
        if not getattr(cc, name) >= 0:
            raise ValueError(f"commands.{name} must be >= 0, got {getattr(cc, name)}")
    if not cc.resample_time_s > 0:
        raise ValueError(f"commands.resample_time_s must be > 0, got {cc.resample_time_s}")
    if not cc.curriculum_interval_s >= 0:
        raise ValueError(f"commands.curriculum_interval_s must be >= 0, got {cc.curriculum_interval_s}")
    for name in ("standing_share", "forward_share"):
        if not 0.0 <= getattr(cc, name) <= 1.0:
            raise ValueError(f"commands.{name} must be in [0, 1], got {getattr(cc, name)}")
    if cc.standing_share + cc.forward_share > 1.0:
        raise ValueError(
            f"commands.standing_share + forward_share must be <= 1, got {cc.standing_share} + {cc.forward_share}"
        )
    if cc.curriculum:  # the curriculum widens from the initial ranges up to the limits
        for init, top in (("init_lin_vel", "lin_vel_limit"), ("init_yaw", "yaw_limit")):
            if getattr(cc, init) > getattr(cc, top):
                raise ValueError(
                    f"commands.{init} ({getattr(cc, init)}) is above commands.{top} ({getattr(cc, top)}): "
                    f"the curriculum widens up to {top} (raise it, or set commands.curriculum=false)"
                )
    if not cc.heading_stiffness > 0:
        raise ValueError(f"commands.heading_stiffness must be > 0, got {cc.heading_stiffness}")
    last = None
    for stage in cc.curriculum_stages:  # read only while the curriculum runs (rollouts switch it off)
        if len(stage) != 4:
            raise ValueError(f"commands.curriculum_stages: each stage is [steps, forward, lin, yaw], got {list(stage)}")
        steps, fwd, lin, yaw = stage
        if not (isinstance(steps, int) and not isinstance(steps, bool) and steps >= 0):
            raise ValueError(f"commands.curriculum_stages: steps must be an int >= 0, got {steps!r}")
        if last is not None and not steps > last:
            raise ValueError(
                f"commands.curriculum_stages: steps must increase from stage to stage, got {steps} after {last}"
            )
        last = steps
        tops = (("forward", fwd, cc.lin_vel_limit), ("lin", lin, cc.lin_vel_limit), ("yaw", yaw, cc.yaw_limit))
        for name, v, top in tops:
            if not 0.0 <= v <= top:
                raise ValueError(f"commands.curriculum_stages: {name} range {v} at {steps} steps is outside [0, {top}]")


class VelocityCommands:
    """Velocity commands ``(N, 3)`` (vx, vy [m/s] in the base frame, yaw rate [rad/s]) and their
    curriculum. See the module docstring."""

    def __init__(self, cfg: CommandsCfg, num_envs: int, dt: float, device: torch.device):
        check_commands_cfg(cfg)
        self.cfg = cfg
        self.num_envs = num_envs
        self.dt = dt
        self.device = device
        n = num_envs
        self.commands = torch.zeros(n, 3, device=device)
        """``(N, 3)`` the commands the policy observes and the rewards track."""
        self.heading_target = torch.zeros(n, device=device)
        """Target heading [rad] of each world, ``(N,)`` (``heading_command`` only)."""
        self.kind = torch.zeros(n, dtype=torch.long, device=device)
        """``(N,)`` long: ``UNIFORM``, ``STANDING`` or ``FORWARD``, the kind of each world's command."""
        self.lin_range = torch.tensor(cfg.init_lin_vel, device=device)
        # one tensor when the curriculum widens every axis: an edit of one range is an edit of both
        self.forward_range = self.lin_range if cfg.curriculum_axes == "all" else self.lin_range.clone()
        self.yaw_range = torch.tensor(cfg.init_yaw, device=device)
        self._widen_every = int(round(cfg.curriculum_interval_s / dt))
        self.widen_age = torch.tensor(0, dtype=torch.long, device=device)
        """Env steps since the curriculum last decided, a scalar."""
        self.window_sum = torch.zeros((), device=device)
        """Sum of the gating term's per-second means over the time-outs since the last decision."""
        self.window_count = torch.zeros((), device=device)
        """How many time-outs that sum holds."""
        self._mixed = cfg.standing_share > 0 or cfg.forward_share > 0
        self.steps = torch.tensor(0, dtype=torch.long, device=device)
        """Env steps taken under the curriculum, a scalar (``curriculum_stages`` read it; a checkpoint
        carries it)."""
        stages = [
            (s, f, lin, y) if cfg.curriculum_axes != "all" else (s, max(f, lin), max(f, lin), y)
            for s, f, lin, y in cfg.curriculum_stages
        ]  # "all": forward and lin are one range
        self._stage_steps = torch.tensor([s[0] for s in stages], dtype=torch.long, device=device)
        """``(S,)`` the step each stage opens at (``curriculum_stages``)."""
        self._stage_floors = torch.tensor([s[1:] for s in stages], dtype=torch.float32, device=device).reshape(-1, 3)
        """``(S, 3)`` each stage's forward, lin and yaw floors."""

    # ------------------------------------------------------------------ sampling
    def due(self, episode_length_buf: torch.Tensor) -> torch.Tensor:
        """Worlds whose command is due for resampling (every ``resample_time_s`` of an episode) ``(N,)``."""
        every = max(1, int(round(self.cfg.resample_time_s / self.dt)))
        return (episode_length_buf % every == 0) & (episode_length_buf > 0)

    def resample(self, mask: torch.Tensor) -> None:
        """New commands for the worlds in ``mask (N,)``.

        Uniform: vx in ``[-lin_range, forward_range]`` (each half from its own range), vy in
        ``+-lin_range``, yaw rate in ``+-yaw_range``; planar commands below ``zero_below`` become 0.
        Then ``standing_share`` of the draws stand and ``forward_share`` walk straight ahead."""
        cc = self.cfg
        n, dev = self.num_envs, self.device
        u = torch.rand(n, 3, device=dev) * 2.0 - 1.0
        vx = u[:, 0] * torch.where(u[:, 0] > 0, self.forward_range, self.lin_range)
        cmd = torch.stack([vx, u[:, 1] * self.lin_range, u[:, 2] * self.yaw_range], dim=-1)
        small = torch.linalg.vector_norm(cmd[:, :2], dim=1) < cc.zero_below
        cmd[:, :2] = cmd[:, :2] * (~small)[:, None]
        if self._mixed:  # one more draw picks the kind (none without shares: the same draws as before)
            k = torch.rand(n, 2, device=dev)
            standing = k[:, 0] < cc.standing_share
            forward = ~standing & (k[:, 0] < cc.standing_share + cc.forward_share)
            lo = torch.clamp(torch.full((), cc.forward_min, device=dev), max=self.forward_range)
            fwd = torch.stack(
                [lo + k[:, 1] * (self.forward_range - lo), torch.zeros_like(vx), torch.zeros_like(vx)], -1
            )
            cmd = torch.where(forward[:, None], fwd, cmd)
            cmd = cmd * (~standing)[:, None]
            kind = UNIFORM + (STANDING - UNIFORM) * standing.long() + (FORWARD - UNIFORM) * forward.long()
            self.kind.copy_(torch.where(mask, kind, self.kind))
        self.commands.copy_(torch.where(mask[:, None], cmd, self.commands))
        if cc.heading_command:  # the same uniform draw, as a heading in [-pi, pi]
            self.heading_target.copy_(torch.where(mask, u[:, 2] * math.pi, self.heading_target))

    def update_heading(self, yaw: torch.Tensor) -> None:
        """Heading mode: yaw-rate commands ``(N,)`` from every world's heading error (``yaw (N,)`` [rad]);
        standing and forward-only worlds get 0."""
        err = torch.remainder(self.heading_target - yaw + math.pi, 2.0 * math.pi) - math.pi
        rate = torch.clamp(self.cfg.heading_stiffness * err, -self.yaw_range, self.yaw_range)
        if self._mixed:
            rate = rate * (self.kind == UNIFORM)
        self.commands[:, 2] = rate

    # ------------------------------------------------------------------ curriculum
    def update_curriculum(self, mask: torch.Tensor, per_sec: torch.Tensor, max_per_s: float) -> None:
        """Widen the ranges by ``curriculum_step`` when the time-outs among the worlds in ``mask (N,)``
        track well: the mean of ``per_sec (N,)`` (the gating term's per-second mean of the episode
        that just ended) above ``curriculum_threshold x max_per_s``.

        The mean is over every time-out of the last ``curriculum_interval_s`` and the rule decides
        once at the end of each such window (a window without a time-out stays open)."""
        cc = self.cfg
        if not cc.curriculum:
            return
        full = mask.float()
        step_sum, step_count = (per_sec * full).sum(), full.sum()
        threshold = cc.curriculum_threshold * max_per_s
        self.widen_age.add_(1)
        due = self.widen_age >= self._widen_every
        self.window_sum.add_(step_sum)
        self.window_count.add_(step_count)
        decide = due & (self.window_count > 0)
        good = decide & (self.window_sum > threshold * self.window_count)
        # the next window starts after each decision, widened or not
        self.window_sum.masked_fill_(decide, 0.0)
        self.window_count.masked_fill_(decide, 0.0)
        self.widen_age.masked_fill_(decide, 0)
        # "forward_first": the other axes widen once the forward range stood at its limit before this window
        at_top = self.forward_range >= cc.lin_vel_limit - 1e-6
        self._widen(self.forward_range, good, cc.lin_vel_limit)
        if cc.curriculum_axes == "all":  # lin_range is forward_range
            self._widen(self.yaw_range, good, cc.yaw_limit)
        elif cc.curriculum_axes == "forward_first":
            self._widen(self.lin_range, good & at_top, cc.lin_vel_limit)
            self._widen(self.yaw_range, good & at_top, cc.yaw_limit)
        self.steps.add_(1)
        if cc.curriculum_stages:
            self._apply_stages()

    def _apply_stages(self) -> None:
        """Raise each range to the highest floor among the stages that ``steps`` reached
        (``curriculum_stages``): a few tensor ops whatever the number of stages."""
        reached = (self.steps >= self._stage_steps).float()[:, None]
        floor = (self._stage_floors * reached).amax(dim=0)  # (3,): 0 where no stage is reached
        for i, rng in enumerate((self.forward_range, self.lin_range, self.yaw_range)):
            rng.copy_(torch.maximum(rng, floor[i]))

    def _widen(self, rng: torch.Tensor, good: torch.Tensor, top: float) -> None:
        """Widen the range ``rng`` (0-d, in place) by ``curriculum_step`` up to ``top`` where ``good`` (0-d bool)."""
        rng.copy_(torch.where(good, (rng + self.cfg.curriculum_step).clamp(max=top), rng))

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, torch.Tensor]:
        """What a checkpoint carries (CPU copies): the ranges ``cmd_lin_range``, ``cmd_forward_range``,
        ``cmd_yaw_range`` and the curriculum's step count ``cmd_steps``."""
        return {
            "cmd_lin_range": self.lin_range.cpu().clone(),
            "cmd_forward_range": self.forward_range.cpu().clone(),
            "cmd_yaw_range": self.yaw_range.cpu().clone(),
            "cmd_steps": self.steps.cpu().clone(),
        }

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`state_dict`. The config's initial ranges are a floor (a resume given wider
        ones trains at them) and a curriculum that had widened further keeps its range, up to the
        limits (``lin_vel_limit``, ``yaw_limit``); with
        ``curriculum`` off the config's ranges are taken as they are. A state without
        ``cmd_forward_range`` (a checkpoint of the ``"all"`` rule) takes ``cmd_lin_range``; one
        without ``cmd_steps`` counts the stages from 0."""
        cc = self.cfg
        if not cc.curriculum:
            self.lin_range.fill_(cc.init_lin_vel)
            self.forward_range.fill_(cc.init_lin_vel)
            self.yaw_range.fill_(cc.init_yaw)
            return
        saved_fwd = state.get("cmd_forward_range", state["cmd_lin_range"])
        lin = state["cmd_lin_range"].to(self.device).clamp(cc.init_lin_vel, cc.lin_vel_limit)
        fwd = saved_fwd.to(self.device).clamp(cc.init_lin_vel, cc.lin_vel_limit)
        yaw = state["cmd_yaw_range"].to(self.device).clamp(cc.init_yaw, cc.yaw_limit)
        if cc.curriculum_axes == "all":  # one tensor
            fwd = torch.maximum(lin, fwd)
        self.lin_range.copy_(lin)
        self.forward_range.copy_(fwd)
        self.yaw_range.copy_(yaw)
        self.steps.fill_(int(state.get("cmd_steps", 0)))
        if cc.curriculum_stages:  # the restored count's floors hold from the first draw on
            self._apply_stages()
