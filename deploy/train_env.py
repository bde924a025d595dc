"""The same rollout in the training env (MuJoCo-Warp, CPU): the other side of the sim2sim gap.

The env is rebuilt from the resolved env config that ``policy.json`` records (``training.env``),
then set to the nominal robot that the native side simulates: flat ground, no domain
randomization, no sensor noise or lags, no curricula, one robot, an episode longer than the run.
The same ``policy.onnx`` drives it on the same command schedule and pushes.
"""

from __future__ import annotations

import numpy as np

from deploy.commands import CommandSchedule, PushSchedule
from deploy.policy import OnnxPolicy
from deploy.report import RolloutRecorder
from deploy.spec import DeployError, PolicySpec


def nominal_env(spec: PolicySpec, seconds: float, seed: int = 0):
    """The training env of ``spec`` (one robot, flat, nominal, see the module docstring)."""
    from cfg import UnknownTaskError, get_task
    from cfg.records import RecordError, env_from_record
    from runs.make import make_env

    tr = spec.training
    if not isinstance(tr, dict) or "task" not in tr or "env" not in tr:
        raise DeployError(f"{spec.path.name} records no training env (training.task, training.env): re-export the run")
    try:
        task = get_task(tr["task"])
        cfg = env_from_record(tr["env"], task.env_cfg(), source=f"{spec.path} training.env")
    except (UnknownTaskError, RecordError) as e:
        raise DeployError(f"{spec.path.name} training env: {e}") from e
    cfg.num_envs, cfg.seed = 1, seed
    cfg.episode_length_s = seconds + 1.0  # no time-out inside the run
    cfg.terrain.kind = "flat"
    cfg.terrain.curriculum = False
    cfg.randomization.enabled = False
    cfg.observations.noise.enabled = False
    cfg.commands.curriculum = False
    cfg.commands.heading_command = False
    cfg.commands.resample_time_s = 1e9
    cfg.commands.init_lin_vel = cfg.commands.init_yaw = 0.0
    return make_env(task, cfg, "cpu")


def training_env_rollout(
    spec: PolicySpec,
    policy: OnnxPolicy,
    schedule: CommandSchedule,
    pushes: PushSchedule | None = None,
    warmup_s: float = 1.0,
    seed: int = 0,
) -> dict:
    """``deploy.report`` dict of the policy in the nominal training env under ``schedule``."""
    import torch

    env = nominal_env(spec, schedule.seconds, seed)
    rec = RolloutRecorder(np.array([a.torque_limit for a in spec.actuators]), spec.contact_threshold, warmup_s)
    clip = spec.clip_actions
    obs = env.get_observations()
    last = np.zeros((env.num_envs, spec.num_actions))
    heading = float(env.euler[0, 2])  # the env spawns at a random yaw; pushes follow it
    for k in range(int(round(schedule.seconds / spec.dt))):
        t = k * spec.dt
        cmd = schedule(t)
        env.commands[:] = torch.as_tensor(cmd, dtype=torch.float32)
        x = torch.cat([obs[g.group] for g in spec.inputs], dim=-1)[:, : spec.input_size]
        act = np.clip(policy(x.numpy()), -clip, clip)
        if pushes is not None:  # the env's own disturbance state, as its pushes during training set it
            w = torch.as_tensor(pushes.wrench(t, float(env.total_mass[0]), heading), dtype=torch.float32)
            env.push_wrench[:] = w
            env.sim.xfrc_applied[:, env.base_body_id] = w
        obs, _, dones, _ = env.step(torch.as_tensor(act, dtype=torch.float32))
        rec.add(
            t,
            cmd,
            env.base_lin_vel.numpy(),
            env.base_ang_vel.numpy(),
            env.foot_forces.numpy(),
            env.torques.numpy(),
            act,
            last,
            env.total_mass.numpy() * float(np.linalg.norm(env.mjm.opt.gravity)),
            env.terminated.numpy(),
            ~dones.numpy(),
        )
        last = np.where(dones.numpy()[:, None], 0.0, act)
    return rec.report(schedule)
