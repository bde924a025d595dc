"""Observation frame layouts: where each component sits in one frame, derived from the robot and the scan.

With ``J`` leg joints and ``H`` height-scan points (``observations.height_map_x/y`` counts), one
frame of each group holds (component: width, in order):

- proprio ``11 + 3J``: clock 2 | command 3 | last actions J | joint pos J | joint vel J | base ang
  vel 3 | euler 3
- privileged ``14 + J + H``: action difference J | base lin vel 3 | friction 1 | contact phase 2 |
  disturbance force 2 | disturbance torque 3 | gait phase 2 | body weight 1 | height map H
- aux ``12 + 3J``: joint pos J | joint vel J | base ang vel 3 | euler 3 | action difference J |
  base lin vel 3 | friction 1 | contact phase 2
- state (critic, disc_state): proprio, then privileged

The CASBOT SE (J = 12, H = 17 x 11 = 187): proprio 47, privileged 213, aux 48, state 260.
"""

from __future__ import annotations

from dataclasses import dataclass


def _spans(sizes: list[tuple[str, int]]) -> dict[str, tuple[int, int]]:
    out, at = {}, 0
    for key, width in sizes:
        out[key] = (at, at + width)
        at += width
    return out


def _width(layout: dict[str, tuple[int, int]]) -> int:
    return max(b for _, b in layout.values())


@dataclass
class ObsLayout:
    """Component -> ``(start, end)`` of one frame of each group (see the module docstring)."""

    proprio: dict[str, tuple[int, int]]
    privileged: dict[str, tuple[int, int]]
    aux: dict[str, tuple[int, int]]

    @property
    def proprio_dim(self) -> int:
        return _width(self.proprio)

    @property
    def privileged_dim(self) -> int:
        return _width(self.privileged)

    @property
    def aux_dim(self) -> int:
        return _width(self.aux)

    @property
    def state_dim(self) -> int:
        return self.proprio_dim + self.privileged_dim

    @property
    def state(self) -> dict[str, tuple[int, int]]:
        """The critic / disc_state frame: proprio, then privileged."""
        p = self.proprio_dim
        return {**self.proprio, **{k: (a + p, b + p) for k, (a, b) in self.privileged.items()}}

    def group_frames(self) -> dict[str, dict[str, tuple[int, int]]]:
        """The frame layout of each observation group (a group is a stack of such frames)."""
        return {
            "policy": self.proprio,
            "privileged": self.privileged,
            "critic": self.state,
            "disc_state": self.state,
            "aux": self.aux,
        }


def observation_layout(num_joints: int, height_points: int) -> ObsLayout:
    """The layout for ``num_joints`` leg joints and a height scan of ``height_points`` points."""
    j = num_joints
    proprio = [("clock", 2), ("command", 3), ("last_actions", j), ("dof_pos", j), ("dof_vel", j)]
    proprio += [("base_ang_vel", 3), ("euler", 3)]
    privileged = [("action_diff", j), ("base_lin_vel", 3), ("friction", 1), ("contact_phase", 2)]
    privileged += [("disturbance_force", 2), ("disturbance_torque", 3), ("gait_phase", 2), ("body_weight", 1)]
    privileged += [("height_map", height_points)]
    aux = [("dof_pos", j), ("dof_vel", j), ("base_ang_vel", 3), ("euler", 3), ("action_diff", j)]
    aux += [("base_lin_vel", 3), ("friction", 1), ("contact_phase", 2)]
    return ObsLayout(_spans(proprio), _spans(privileged), _spans(aux))


def env_layout(cfg) -> ObsLayout:
    """The layout of an env config (``envs.config.EnvCfg``): its robot's joints and its height scan."""
    o = cfg.observations
    return observation_layout(cfg.robot.num_joints, int(o.height_map_x[2]) * int(o.height_map_y[2]))
