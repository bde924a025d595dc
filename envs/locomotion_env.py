"""Rough-terrain humanoid locomotion env on MuJoCo-Warp, serving rsl-rl's ``VecEnv`` contract.

The robot is ``cfg.robot`` (``envs.robots.RobotCfg``, given by the task). Hot path: on CUDA
the whole control step (action lag, pushes, physics substeps, state, rewards, terminations,
resets, curriculum, randomization, observations) is captured once as one CUDA graph (torch ops
and MuJoCo-Warp kernels on the same stream) and replayed every step (``envs.graph.StepGraph``);
on the CPU the same code runs eagerly. Resets, curriculum, randomization and fault recovery are
masked tensor ops (no host syncs, no per-env Python loops), and all state that survives a step
lives in persistent tensors updated in place (what graph replay needs). The step's parts have
their owners: commands (``envs.mdp.commands``), the terrain curriculum (``envs.mdp.curriculum``),
the lags (``envs.mdp.lags``), the pushes (``envs.mdp.events``), the faults
(``envs.mdp.terminations``), the reward table (``envs.mdp.reward_manager``), the logged scalars
(``envs.mdp.metrics.StepLog``) and the observation groups (``envs.mdp.observations``: ``policy``,
``privileged``, ``critic``, and for the student ``aux`` and ``disc_state``, each a stack of frames
whose components ``envs.mdp.layout`` orders).
"""

from __future__ import annotations

import dataclasses
import math

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict
from torch.profiler import record_function

from envs.checks import check_env_cfg
from envs.config import EnvCfg
from envs.graph import StepGraph
from envs.mdp import gait
from envs.mdp import randomization as dr
from envs.mdp.commands import VelocityCommands
from envs.mdp.curriculum import TerrainCurriculum
from envs.mdp.events import Pushes, spawn_qpos
from envs.mdp.lags import Lags
from envs.mdp.layout import ObsLayout, env_layout
from envs.mdp.math import euler_xyz_from_quat, quat_rotate_inverse, yaw_from_quat
from envs.mdp.metrics import StepLog
from envs.mdp.observations import ObservationManager
from envs.mdp.reward_manager import RewardManager
from envs.mdp.terminations import TERMINATION_CAUSES, Faults, termination_causes
from envs.robots.actuators import actuator_table
from envs.scene import build_model, scene_index
from envs.sim import Simulation
from envs.terrain import Terrain, TorchTerrain


class CasbotLocomotionEnv(VecEnv):
    """Vectorized humanoid locomotion env (the robot of ``cfg.robot``). See the module docstring
    for the observation groups."""

    def __init__(self, cfg: EnvCfg, device: str = "cpu"):
        check_env_cfg(cfg)  # every range first: nothing is built from a config that makes no sense
        self.cfg = cfg
        self.device = torch.device(device)
        self.num_envs = cfg.num_envs
        cfg.robot.validate()
        self.num_actions = cfg.robot.num_joints
        self.dof_names: tuple[str, ...] = tuple(cfg.robot.joints)
        """Names of the actuated leg joints, in action order."""
        self.layout: ObsLayout = env_layout(cfg)
        """Where each component sits in one frame of each observation group."""
        self.dt = cfg.sim.dt * cfg.sim.decimation
        self.max_episode_length = int(math.ceil(cfg.episode_length_s / self.dt))
        torch.manual_seed(cfg.seed)
        # the order of the setup steps is the order of their random draws (terrain levels, resets)
        self._setup_model()
        self._setup_state()
        self._setup_terrain_curriculum()
        self._setup_observations()
        self._setup_rewards()
        self._setup_gait()
        self.step_graph = StepGraph(self, self._pre_physics, self.sim, self._post_physics)
        """The control step, eager or as captured CUDA graphs (``envs.graph``)."""
        self.extras: dict = {}
        self._reset_all()

    # ------------------------------------------------------------------ setup
    def _setup_model(self) -> None:
        """Terrain, actuator table, compiled MuJoCo model, the batched simulation, model ids."""
        cfg = self.cfg
        self.terrain = Terrain(cfg.terrain)
        c = cfg.control
        self.actuators = actuator_table(cfg.robot, c.actuator, c.action_scale, c.natural_freq_hz, c.damping_ratio)
        """Nominal per-joint kp, kd, armature, torque limit and action scale (``cfg.control``)."""
        self.mjm = build_model(cfg.robot, self.terrain, cfg.static_friction, self.actuators)
        self.sim = Simulation(self.mjm, self.num_envs, cfg.sim, self.device)
        self.tterrain = TorchTerrain(self.terrain, self.device)
        self._resolve_ids()

    def _setup_state(self) -> None:
        """Per-world state buffers, the command curriculum's state, the step's persistent in/outputs."""
        cfg = self.cfg
        n, dev = self.num_envs, self.device
        self._episode_length_buf = torch.zeros(n, dtype=torch.long, device=dev)
        self._episode_start = torch.zeros(n, dtype=torch.long, device=dev)
        """``episode_length_buf`` at which each world's current episode began to be counted, ``(N,)``
        long: 0, except for the first episode after an assignment (rsl-rl's random initial lengths)."""
        self.command_manager = VelocityCommands(cfg.commands, n, self.dt, dev)
        """The velocity commands, their sampling and curriculum (``envs.mdp.commands``)."""
        self.commands = self.command_manager.commands
        """``(N, 3)`` vx, vy [m/s] (base frame), yaw rate [rad/s]: the command manager's tensor."""
        self.heading_target = self.command_manager.heading_target
        self.actions = torch.zeros(n, self.num_actions, device=dev)
        self.last_actions = torch.zeros_like(self.actions)
        self.last_last_actions = torch.zeros_like(self.actions)
        self.last_dof_vel = torch.zeros(n, self.num_actions, device=dev)
        self.friction = torch.full((n,), cfg.static_friction, device=dev)
        self.total_mass = torch.zeros(n, device=dev)
        self.motor_offset = torch.zeros(n, self.num_actions, device=dev)
        self.lags = Lags(cfg.randomization, cfg.sim.dt, cfg.sim.decimation, self.leg_qpos_ids, self.leg_dof_ids, n, dev)
        """The lags of the randomization table and their histories (``envs.mdp.lags``)."""
        self.pushes = Pushes(cfg.randomization, n, self.dt, dev)
        """The pushes of the randomization table (``envs.mdp.events``); ``push_wrench`` is its wrench."""
        self.push_wrench = self.pushes.wrench
        self.faults = Faults(n, dev)
        """Fault flags and counts (``envs.mdp.terminations``)."""
        # step inputs/outputs (persistent: the captured graph reads and writes these)
        self._actions_in = torch.zeros(n, self.num_actions, device=dev)
        self._rewards = torch.zeros(n, device=dev)
        self._dones = torch.zeros(n, dtype=torch.bool, device=dev)
        self._time_outs = torch.zeros(n, dtype=torch.bool, device=dev)
        self.terminated = torch.zeros(n, dtype=torch.bool, device=dev)
        """``(N,)`` this step's terminations (fall or base contact; not time-outs or faults), read by
        the ``termination`` reward term."""
        self.termination_causes = torch.zeros(n, len(TERMINATION_CAUSES), dtype=torch.bool, device=dev)
        """``(N, 3)`` which of ``TERMINATION_CAUSES`` held this step (several may; none for a fault)."""
        self._log: dict[str, torch.Tensor] = {}
        self._log_values = torch.zeros(0, device=dev)

    def _setup_terrain_curriculum(self) -> None:
        """Each world's terrain block and the curriculum that moves it (``envs.mdp.curriculum``); the
        env's ``terrain_levels``, ``terrain_cols``, ``env_origins``, ``spawn_xy``, ``cmd_path`` are
        the curriculum's tensors."""
        cfg = self.cfg
        tc = TerrainCurriculum(
            cfg.terrain, self.tterrain, self.num_envs, cfg.episode_length_s, cfg.env_id_offset, self.device
        )
        self.terrain_curriculum = tc
        self.terrain_levels, self.terrain_cols, self.env_origins = tc.levels, tc.cols, tc.origins
        self.spawn_xy, self.cmd_path = tc.spawn_xy, tc.cmd_path

    def _setup_observations(self) -> None:
        """The observation groups' builder (``envs.mdp.observations``): frame stacks, sensor noise,
        height-scan points."""
        om = ObservationManager(
            self.cfg.observations, self.layout, self.num_envs, self.cfg.robot.base_height_target, self.device
        )
        self.obs_manager = om
        self.height_points, self.height_map_offset = om.height_points, om.height_map_offset

    def _setup_rewards(self) -> None:
        """The reward table (``envs.mdp.reward_manager``: terms, episode sums and means), the yaw-rate
        filter its terms read, and the step's log."""
        cfg = self.cfg
        n, dev = self.num_envs, self.device
        rm = RewardManager(cfg.rewards, self.dof_names, self.dt, n, dev)
        self.reward_manager = rm
        """The reward table, its clip and episode sums (``envs.mdp.reward_manager``)."""
        self.reward_terms = rm.terms
        # the manager's tensors under the env's names (tests, diagnostics and the rsl-rl setter read them)
        self._episode_sums, self._last_episode_means = rm.sums, rm.last_means
        self.episode_sums, self.last_episode_means = rm.episode_sums, rm.last_episode_means
        self.has_finished_episode = rm.has_finished_episode
        filter_s = rm.yaw_filter_s()  # a term that reads the filtered yaw rate says so (its ``needs``)
        self._yaw_filter_alpha = min(1.0, self.dt / filter_s) if filter_s > 0 else 0.0
        self.yaw_rate_filtered = torch.zeros(n, device=dev)
        """Exponential moving average of the body yaw rate [rad/s], ``(N,)``, with the time constant
        the reward terms ask for (``RewardManager.yaw_filter_s``; updated only when that is > 0; 0
        after a reset)."""
        self._keep_mode_time = rm.needs("foot_mode_time")
        self.foot_mode_time = torch.zeros(n, 2, device=dev)
        """Time [s] each foot ``[left, right]`` has held its contact state, ``(N, 2)`` (kept only when
        an active reward term needs it: ``feet_air_time``; 0 after a reset)."""
        self._mode_contact = torch.zeros(n, 2, dtype=torch.bool, device=dev)
        self._keep_foot_vel = rm.needs("foot_xy_vel")
        self.foot_xy_vel = torch.zeros(n, 2, 2, device=dev)
        """Planar velocity [m/s] of each foot ``[left, right]`` over the last control step, ``(N, 2, 2)``
        (kept only when an active reward term needs it: ``feet_slide``; 0 on the first step after a reset)."""
        self._last_foot_xy = torch.zeros(n, 2, 2, device=dev)
        self._foot_xy_tracked = torch.zeros(n, dtype=torch.bool, device=dev)
        self.step_log = StepLog(rm.names, dev)
        """What ``step`` logs (``envs.mdp.metrics``)."""

    def _setup_gait(self) -> None:
        """The gait clock as a table over the episode step (``envs.mdp.gait.gait_table``)."""
        g = self.cfg.gait
        self._gait_table = gait.gait_table(
            self.max_episode_length + 1, self.dt, g.cycle_time, g.ds_fraction, g.swing_height, self.device
        )  # (max_episode_length + 1, 7)

    def _resolve_ids(self) -> None:
        """Model indices of the robot's parts, its default pose and base inertia (``envs.scene.SceneIndex``);
        the env carries each of the index's fields as an attribute of its own name."""
        self.scene_index = scene_index(self.mjm, self.cfg.robot, self.actuators.action_scale, self.device)
        for f in dataclasses.fields(self.scene_index):
            setattr(self, f.name, getattr(self.scene_index, f.name))

    # ------------------------------------------------------------------ VecEnv API
    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Steps since each env's reset ``(N,)`` long."""
        return self._episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        """Assigned lengths start partial episodes: rsl-rl's random initial lengths (a new run, and
        every resume) make each world's first episode end early. Such an episode's per-second
        term means count from the assigned length, and it moves no terrain level: it is often
        too short to walk out of its block, so it could mostly only demote. The term sums restart
        with the count, so an assignment mid-episode divides only the steps after it by their
        count."""
        # written in place: rsl-rl assigns a new tensor, and the captured step graph must keep
        # reading the same buffer
        self._episode_length_buf.copy_(value)
        self._episode_start.copy_(self._episode_length_buf)
        self._episode_sums.zero_()

    def get_observations(self) -> TensorDict:
        """Current observations (a copy: the env's own buffers change in place every step)."""
        return self.obs.clone()

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Apply ``actions (N, J)`` for one control step; returns obs, rewards (N,), dones (N,), extras.

        The returned tensors are copies, safe to keep across steps (rsl-rl keeps ``obs``).
        """
        self._actions_in.copy_(actions)
        self.step_graph.step()
        extras = {
            "time_outs": self._time_outs.clone(),
            "log": dict(zip(self._log, self._log_values.clone().unbind(0), strict=True)),
        }
        self.extras = extras
        return self.obs.clone(), self._rewards.clone(), self._dones.clone(), extras

    def _pre_physics(self) -> None:
        """Actions in, action lag resolved per physics substep, pushes."""
        with record_function("env/actions_lag_pushes"):
            clip = self.cfg.control.clip_actions
            self.last_last_actions.copy_(self.last_actions)
            self.last_actions.copy_(self.actions)
            # a world with a non-finite action acts with zeros and is reset as a fault (``_check_termination``)
            self.actions.copy_(self.faults.screen_actions(self._actions_in).clamp(-clip, clip))
            self.last_dof_vel.copy_(self.sim.qvel[:, self.leg_dof_ids])
            a = self.lags.push_actions(self.actions)  # the lagged action of each physics substep (dec, N, J)
            self.sim.ctrl_sub.copy_(self.default_dof_pos + self.action_scale * a + self.motor_offset)
            if self.pushes.enabled:  # the push wrench onto the base (world-frame force and torque at the COM)
                self.sim.xfrc_applied[:, self.base_body_id] = self.pushes.step(self.total_mass, self.base_inertia)

    def _post_physics(self) -> None:
        """State, rewards, terminations, resets, observations into the persistent outputs.

        The ``env/...`` ranges label the phases in a torch.profiler trace (``bench.py --profile_env``);
        they cost nothing in graph replay.
        """
        with record_function("env/state"):
            self._episode_length_buf += 1
            self._compute_state()
            if self._yaw_filter_alpha > 0:
                self.yaw_rate_filtered.lerp_(self.base_ang_vel[:, 2], self._yaw_filter_alpha)
            if self._keep_mode_time:
                gait.update_mode_time(self.foot_mode_time, self._mode_contact, self.foot_contact, self.dt)
            if self._keep_foot_vel:
                xy = self.sim.site_xpos[:, self.foot_site_ids, :2]
                gait.update_foot_velocity(self.foot_xy_vel, self._last_foot_xy, self._foot_xy_tracked, xy, self.dt)
            if self.terrain_curriculum.tracks_path:  # the step's command, turned by the robot's own yaw
                self.terrain_curriculum.integrate(self.commands, self.euler[:, 2], self.dt)
            self.lags.push_snapshots(self.sim.snap_qpos, self.sim.snap_qvel)
        with record_function("env/terminations"):
            terminated, time_outs, faults = self._check_termination()
            dones = terminated | time_outs | faults
            self.terminated.copy_(terminated)
        with record_function("env/rewards"):
            # a faulted world's state is garbage: no reward and no contribution to the term logs
            rewards = self._compute_rewards(exclude=faults)
            self._update_episode_logs(dones)
            self.step_log.take_health(self)
        with record_function("env/reset"):
            # commands due on the timer are drawn with the reset worlds' (one draw for both)
            self._reset(
                dones,
                curriculum=True,
                faults=faults,
                resample=self.command_manager.due(self.episode_length_buf),
                fell=terminated,
            )
            self._compute_state(only=dones)
        with record_function("env/observations"):
            self.obs = self._compute_observations(dones)
        self._rewards.copy_(rewards)
        self._dones.copy_(dones)
        self._time_outs.copy_(time_outs)
        self._log = self._log_dict()

    # ------------------------------------------------------------------ state
    def _compute_state(self, only: torch.Tensor | None = None) -> None:
        """Per-step quantities read by rewards, terminations and observations (all ``(N, ...)``).

        ``only`` (after resets) refreshes the quantities derived from qpos/qvel; kinematic ones
        (feet) keep the pre-reset values until the next physics step for the reset worlds.
        """
        s = self.sim
        qpos, qvel = s.qpos, s.qvel
        self.base_pos = qpos[:, 0:3]
        self.base_quat = qpos[:, 3:7]
        self.base_lin_vel = quat_rotate_inverse(self.base_quat, qvel[:, 0:3])
        self.base_ang_vel = qvel[:, 3:6]  # free joint angular velocity is in the body frame
        self.euler = euler_xyz_from_quat(self.base_quat)
        self.dof_pos = qpos[:, self.leg_qpos_ids]
        self.dof_vel = qvel[:, self.leg_dof_ids]
        self.base_height = self.base_pos[:, 2] - self.tterrain.height_at(self.base_pos[:, :2])
        # the step keeps episode_length_buf <= max_episode_length (time-out); the clamp guards assignments
        row = self._gait_table[self.episode_length_buf.clamp(0, self.max_episode_length)]
        if self.cfg.gait.still_command > 0:  # a config constant: the captured step holds this branch or not
            row = gait.hold_still(row, self._gait_table[0], self.commands, self.cfg.gait.still_command)
        self.phase = row[:, 0]
        self.stance_mask = row[:, 1:3]
        self.swing_target = row[:, 3:5]
        self.gait_clock = row[:, 5:7]
        if only is not None:
            return
        self.dof_acc = (self.dof_vel - self.last_dof_vel) / self.dt
        self.torques = s.actuator_force
        sd = s.sensordata
        self.foot_forces = sd[:, self.foot_touch_adr]
        self.foot_contact = self.foot_forces > self.cfg.control.contact_threshold
        self.collision_forces = sd[:, self.collision_touch_adr]
        self.base_contact_force = sd[:, self.termination_touch_adr].sum(dim=-1)
        foot_pos = s.site_xpos[:, self.foot_site_ids]  # (N, 2, 3)
        self.foot_height = foot_pos[..., 2] - self.tterrain.height_at(foot_pos[..., :2])

    # ------------------------------------------------------------------ rewards
    @property
    def active_reward_names(self) -> list[str]:
        """Names of the reward terms with a non-zero weight: the rows of ``reward_breakdown``."""
        return list(self.reward_manager.active_names)

    def reward_breakdown(self) -> torch.Tensor:
        """Weighted reward terms of the current state ``(K, N)``, one row per ``active_reward_names``.

        Each row is weight x term (x control dt under ``scale_by_dt``), NaN/inf set to 0: what one
        step adds to the return before the sum of the rows without ``after_clip`` is clipped
        (``only_positive``). The step computes its reward with this; after ``step`` returns,
        worlds that reset hold their reset state.
        """
        return self.reward_manager.breakdown(self)

    def _compute_rewards(self, exclude: torch.Tensor | None = None) -> torch.Tensor:
        """Weighted sum of the reward terms ``(N,)`` (``RewardManager.compute``); worlds in
        ``exclude (N,)`` (physics faults) get 0 for every term."""
        return self.reward_manager.compute(self, exclude)

    def _update_episode_logs(self, dones: torch.Tensor) -> None:
        """The worlds in ``dones (N,)`` store their episodes' per-second term means (counted steps only)."""
        secs = ((self.episode_length_buf - self._episode_start).float() * self.dt).clamp(min=self.dt)
        self.reward_manager.end_episodes(dones, secs)

    def _log_dict(self) -> dict[str, torch.Tensor]:
        """Logged scalars (``envs.mdp.metrics.StepLog``) as row views of one tensor (``step`` copies it
        once for ``extras``)."""
        self._log_values = self.step_log.values(self)
        return dict(zip(self.step_log.names, self._log_values.unbind(0), strict=True))

    # ------------------------------------------------------------------ terminations
    def _check_termination(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """This step's ``(terminated, time_outs, faults)``, each ``(N,)`` bool (``envs.mdp.terminations``);
        counts the faults. A faulted world is neither terminated nor timed out."""
        tc = self.cfg.termination
        s = self.sim
        faults = self.faults.check(s.qpos, s.qvel, s.overflow, tc.max_joint_vel)
        causes = termination_causes(self.base_height, self.euler, self.base_contact_force, tc) & ~faults[:, None]
        self.termination_causes.copy_(causes)
        terminated = causes.any(dim=-1)
        time_outs = (self.episode_length_buf >= self.max_episode_length) & ~terminated & ~faults
        return terminated, time_outs, faults

    # ------------------------------------------------------------------ resets
    def _reset(
        self,
        mask: torch.Tensor,
        curriculum: bool,
        faults: torch.Tensor | None = None,
        resample: torch.Tensor | None = None,
        fell: torch.Tensor | None = None,
    ) -> None:
        """Reset the worlds in ``mask (N,)`` bool: curricula, randomization, pose, buffers.

        ``curriculum``: the resets end episodes, so the curricula judge them (the terrain's under
        ``terrain.curriculum``, the commands' under ``commands.curriculum``); False for placements.
        ``faults (N,)``: worlds reset for a physics fault; they make no curriculum move (their
        displacement is a blow-up, not a walk) and keep their level and the command ranges.
        ``resample (N,)``: further worlds that draw new commands (the resampling timer).
        ``fell (N,)``: worlds whose episode ended in a termination (fall, base contact), not a time-out.
        """
        if curriculum:
            moved = mask if faults is None else mask & ~faults
            if self.cfg.terrain.curriculum:  # a partial episode (random initial length) is no verdict on its block
                xy = self.sim.qpos[:, :2]
                self.terrain_curriculum.update(moved & (self._episode_start == 0), xy, self.commands, fell)
            if self.cfg.commands.curriculum:
                self._update_command_curriculum(moved)
        self.terrain_curriculum.assign_blocks(mask)
        with record_function("env/reset/randomization"):
            dr.sample(self, mask)
        with record_function("env/reset/sim_reset_worlds"):
            # on the CPU a host branch is free and mujoco_warp's reset_data costs milliseconds of
            # Python per call (it defines its kernels on every call); on CUDA it runs in the graph
            if self.device.type == "cuda" or bool(mask.any()):
                self.sim.reset_worlds(mask)

        # pose: block centre + random xy offset, random yaw, default joints
        qpos = spawn_qpos(self.default_qpos, self.env_origins[:, :2], self.cfg.spawn_xy_range, self.tterrain.height_at)
        m1 = mask[:, None]
        self.sim.qpos.copy_(torch.where(m1, qpos, self.sim.qpos))
        self.terrain_curriculum.start_episodes(mask, qpos[:, 0:2])
        self.yaw_rate_filtered.masked_fill_(mask, 0.0)  # the robot starts at rest
        self.foot_mode_time.masked_fill_(mask[:, None], 0.0)
        self._mode_contact.masked_fill_(mask[:, None], False)
        self._foot_xy_tracked.masked_fill_(mask, False)
        self.sim.qvel.masked_fill_(m1, 0.0)
        self.sim.qacc_warmstart.masked_fill_(m1, 0.0)
        self.sim.xfrc_applied.masked_fill_(mask[:, None, None], 0.0)

        # env buffers
        self.episode_length_buf.masked_fill_(mask, 0)
        self._episode_start.masked_fill_(mask, 0)
        for b in (self.actions, self.last_actions, self.last_last_actions, self.last_dof_vel):
            b.masked_fill_(m1, 0.0)
        self.pushes.reset(mask)
        self.command_manager.resample(mask if resample is None else mask | resample)
        if self.cfg.commands.heading_command:  # every world, every step (_reset runs once per step)
            self.command_manager.update_heading(yaw_from_quat(self.sim.qpos[:, 3:7]))
        self.lags.reset(mask, self.sim.qpos, self.sim.qvel)

    def _reset_all(self) -> None:
        """Reset every world (no curriculum move), its state and its first observation."""
        all_envs = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        self._reset(all_envs, curriculum=False)
        self._compute_state()
        self.obs = self._compute_observations(all_envs)

    def terrain_moves(
        self, fell: torch.Tensor | None = None, demotion: str | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The terrain curriculum's verdict on every world's episode so far, ``(up, down)``, both
        ``(N,)`` bool (``envs.mdp.curriculum.TerrainCurriculum.moves``); ``fell (N,)``: episodes
        that ended in a termination; ``demotion``: another rule than the config's."""
        return self.terrain_curriculum.moves(self.sim.qpos[:, :2], self.commands, fell, demotion)

    @property
    def cmd_lin_range(self) -> torch.Tensor:
        """The command curriculum's |vy| and backward range [m/s] (0-d; also the forward range
        under ``commands.curriculum_axes == "all"``)."""
        return self.command_manager.lin_range

    @property
    def cmd_forward_range(self) -> torch.Tensor:
        """The command curriculum's forward range [m/s] (0-d)."""
        return self.command_manager.forward_range

    @property
    def cmd_yaw_range(self) -> torch.Tensor:
        """The command curriculum's yaw-rate range [rad/s] (0-d)."""
        return self.command_manager.yaw_range

    @property
    def curriculum_max_per_s(self) -> float:
        """The largest per-second episode mean of the weighted term that gates the command curriculum
        (``commands.curriculum_term``; a perfect tracker's): it widens above
        ``curriculum_threshold`` times this."""
        return self.reward_manager.max_per_s(self.cfg.commands.curriculum_term, self.dt)

    def _update_command_curriculum(self, mask: torch.Tensor) -> None:
        """The command curriculum on the time-outs among the worlds in ``mask (N,)``, gated by the
        per-second means of ``commands.curriculum_term`` of the episodes that just ended
        (``_update_episode_logs`` stored them before the reset)."""
        per_sec = self.last_episode_means[self.cfg.commands.curriculum_term]
        timed_out = mask & (self.episode_length_buf >= self.max_episode_length)
        self.command_manager.update_curriculum(timed_out, per_sec, self.curriculum_max_per_s)

    # ------------------------------------------------------------------ observations
    def _compute_observations(self, reset: torch.Tensor) -> TensorDict:
        """Every observation group (``envs.mdp.observations.ObservationManager.compute``); ``reset (N,)``
        envs get their frame stacks refilled, and envs whose frames were not finite are flagged for a
        fault reset at the next step."""
        obs, fault = self.obs_manager.compute(self, reset)
        self.faults.obs.copy_(fault)
        return obs

    # ------------------------------------------------------------------ misc
    def place_envs(self, levels: torch.Tensor, cols: torch.Tensor) -> None:
        """Pin envs to terrain blocks (evaluation) and reset them there."""
        self.terrain_curriculum.place(levels, cols)
        self._reset_all()

    def curriculum_state(self) -> dict[str, torch.Tensor]:
        """The training state a checkpoint must carry to resume the curricula (CPU copies).

        ``terrain_levels`` ``(N,)``, the command ranges ``cmd_lin_range``, ``cmd_forward_range``,
        ``cmd_yaw_range`` and the command curriculum's step count ``cmd_steps`` (scalars). Columns
        are not saved (fixed by env index and ``env_id_offset``), nor is the physics state: resumed
        worlds restart at their block origins.
        """
        return {**self.terrain_curriculum.state_dict(), **self.command_manager.state_dict()}

    def load_curriculum_state(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`curriculum_state` and reset every world onto its restored block.

        Terrain levels and command ranges are restored; columns stay this env's own assignment
        (so each rank of a multi-GPU run keeps its own). With a different env count the saved
        levels are resampled with replacement, which keeps their distribution. The command ranges
        follow ``envs.mdp.commands.VelocityCommands.load_state_dict``: the config's initial ranges
        are a floor (``--set env.commands.init_lin_vel=1.5`` on a resume trains at 1.5, never past
        the limits), a wider range reached by the curriculum stays, and with ``commands.curriculum``
        off the config's ranges are taken as they are.
        """
        levels = self.terrain_curriculum.saved_levels(state)
        self.command_manager.load_state_dict(state)
        self.place_envs(levels, self.terrain_cols.clone())

    def terrain_type_of_envs(self) -> torch.Tensor:
        """Terrain type (``envs.terrain.TerrainType``) of each env ``(N,)``."""
        return self.tterrain.types[self.terrain_cols]

    def close(self) -> None:
        pass
