"""MuJoCo-Warp simulation: batched model/data, zero-copy torch views, and a graph-captured step.

One control step = ``decimation`` physics substeps. Each substep loads its own control row
(``ctrl_sub[k]``, so an action lag can be resolved at physics resolution) and stores a snapshot of
``qpos``/``qvel`` (``snap_qpos[k]``, ``snap_qvel[k]``, for observation lags at physics resolution).
The whole control step (all substeps, loads and snapshots) is captured once and replayed: a CUDA
graph on CUDA, Warp's recorded C++ replay on the CPU (bit-identical to launching the kernels).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import mujoco_warp as mjw
import torch
import warp as wp
from mujoco_warp import OverflowType

wp.config.quiet = True

FAULT_OVERFLOWS = int(
    OverflowType.NEFC
    | OverflowType.NJMAX_NNZ
    | OverflowType.BROADPHASE
    | OverflowType.NARROWPHASE
    | OverflowType.CCD
    | OverflowType.HFIELD
    | OverflowType.EPA_HORIZON
)
"""Overflow bits that mean lost contacts/constraints (the world is reset). Solver iteration limits
(``ITERATIONS``, ``LS_ITERATIONS``) only mean an early stop and are not faults."""

OVERFLOW_BITS: dict[str, int] = {b.name.lower(): int(b) for b in OverflowType if int(b) != 0}
"""Every overflow flag by name (counted per flag in ``envs.mdp.terminations.Faults.overflow_bit_counts``)."""

# Model fields given one copy per world so domain randomization can write them.
BATCHED_MODEL_FIELDS = (
    "body_mass",
    "body_ipos",
    "body_inertia",
    "geom_friction",
    "geom_solref",
    "dof_damping",
    "dof_armature",
    "dof_frictionloss",
    "actuator_gainprm",
    "actuator_biasprm",
    "actuator_forcerange",
)


@wp.kernel
def _load_ctrl(src: wp.array3d(dtype=float), k: int, dst: wp.array2d(dtype=float)):
    w, j = wp.tid()
    dst[w, j] = src[k, w, j]


@wp.kernel
def _store_snapshot(src: wp.array2d(dtype=float), k: int, dst: wp.array3d(dtype=float)):
    w, j = wp.tid()
    dst[k, w, j] = src[w, j]


@dataclass
class SimCfg:
    """Physics settings. ``dt`` x ``decimation`` is the control period."""

    dt: float = 0.005
    """Physics timestep [s] (200 Hz)."""
    decimation: int = 4
    """Physics substeps per control step (control at 50 Hz)."""
    nconmax: int = 48
    """Contact slots per world (13 collision spheres; stairs can double foot contacts)."""
    njmax: int = 160
    """Constraint rows per world (pyramidal contacts x4 + joint friction and limits)."""
    use_cuda_graph: bool = True
    """Capture the physics substeps of a control step as one graph: a CUDA graph on CUDA, Warp's
    recorded C++ replay on the CPU (~12x faster than launching the kernels from Python there)."""
    graph_scope: str = "env"
    """On CUDA with ``use_cuda_graph`` (``envs.graph.StepGraph``): ``"env"`` captures the whole env
    step (action lag, pushes, physics substeps, state, rewards, terminations, resets,
    randomization, observations) in one CUDA graph; ``"split"`` captures the torch work before
    and after the physics as two graphs around the physics' own warp graph (3 launches per step);
    ``"physics"`` captures only the physics substeps and runs the torch work eagerly (the
    launch-bound first version, kept for comparison)."""

    def __post_init__(self) -> None:
        if self.graph_scope not in ("env", "split", "physics"):
            raise ValueError(f"SimCfg.graph_scope must be 'env', 'split' or 'physics', got {self.graph_scope!r}")
        if self.decimation < 1 or self.dt <= 0:
            raise ValueError(f"SimCfg needs dt > 0 and decimation >= 1, got dt={self.dt}, decimation={self.decimation}")


def _wp_device(device: str) -> str:
    dev = torch.device(device)
    return "cpu" if dev.type == "cpu" else f"cuda:{dev.index or 0}"


class Simulation:
    """Batched MuJoCo-Warp simulation of ``num_worlds`` copies of ``mjm``.

    Torch views (zero-copy, shape ``(num_worlds, ...)``): ``qpos (N, nq)``, ``qvel (N, nv)``,
    ``qacc (N, nv)``, ``ctrl (N, nu)``, ``xfrc_applied (N, nbody, 6)``, ``sensordata (N, nsensor)``,
    ``actuator_force (N, nu)``, ``xpos (N, nbody, 3)``, ``site_xpos (N, nsite, 3)``,
    ``overflow (N,)``, ``ctrl_sub (decimation, N, nu)``, ``snap_qpos (decimation, N, nq)``,
    ``snap_qvel (decimation, N, nv)``; batched model fields in ``self.model_fields[name]``.
    """

    def __init__(self, mjm: mujoco.MjModel, num_worlds: int, cfg: SimCfg, device: str):
        self.mjm = mjm
        self.cfg = cfg
        self.num_worlds = num_worlds
        self.torch_device = torch.device(device)
        self.wp_device = _wp_device(device)
        mjm.opt.timestep = cfg.dt
        with wp.ScopedDevice(self.wp_device):
            self.m = mjw.put_model(mjm, batch_sizes={f: num_worlds for f in BATCHED_MODEL_FIELDS})
            self.m.opt.warn_overflow = 0  # overflows are counted per world and reset, not printed
            self.d = mjw.make_data(mjm, nworld=num_worlds, nconmax=cfg.nconmax, njmax=cfg.njmax)
            n, dec = num_worlds, cfg.decimation
            self._ctrl_sub = wp.zeros((dec, n, mjm.nu), dtype=float)
            self._snap_qpos = wp.zeros((dec, n, mjm.nq), dtype=float)
            self._snap_qvel = wp.zeros((dec, n, mjm.nv), dtype=float)
            self._reset_mask = wp.zeros(n, dtype=bool)
        t = wp.to_torch
        d = self.d
        self.qpos = t(d.qpos)
        self.qvel = t(d.qvel)
        self.qacc = t(d.qacc)
        self.qacc_warmstart = t(d.qacc_warmstart)
        self.ctrl = t(d.ctrl)
        self.xfrc_applied = t(d.xfrc_applied)
        self.sensordata = t(d.sensordata)
        self.actuator_force = t(d.actuator_force)
        self.xpos = t(d.xpos)
        self.site_xpos = t(d.site_xpos)
        self.overflow = t(d.overflow)
        self.ctrl_sub = t(self._ctrl_sub)
        self.snap_qpos = t(self._snap_qpos)
        self.snap_qvel = t(self._snap_qvel)
        self.reset_mask = t(self._reset_mask)
        self.model_fields: dict[str, torch.Tensor] = {f: t(getattr(self.m, f)) for f in BATCHED_MODEL_FIELDS}
        self.default_model_fields = {k: v.clone() for k, v in self.model_fields.items()}
        self._graph = None
        self.use_graph = cfg.use_cuda_graph

    # ------------------------------------------------------------------ stepping
    def _control_step(self) -> None:
        n, nu, nq, nv = self.num_worlds, self.mjm.nu, self.mjm.nq, self.mjm.nv
        for k in range(self.cfg.decimation):
            wp.launch(_load_ctrl, dim=(n, nu), inputs=[self._ctrl_sub, k, self.d.ctrl])
            mjw.step(self.m, self.d)
            wp.launch(_store_snapshot, dim=(n, nq), inputs=[self.d.qpos, k, self._snap_qpos])
            wp.launch(_store_snapshot, dim=(n, nv), inputs=[self.d.qvel, k, self._snap_qvel])

    def step(self, inline: bool = False) -> None:
        """Advance every world by one control step (``decimation`` substeps).

        ``inline``: launch the kernels on the current warp stream even on CUDA (used while the env
        captures its whole step into an enclosing graph).
        """
        with wp.ScopedDevice(self.wp_device):
            if inline or not self.use_graph:
                self._control_step()
                return
            if self._graph is None:
                # this call's step runs eagerly (it compiles the kernels outside the capture); the
                # capture only records the next ones: launching it now would step twice
                self._control_step()
                with wp.ScopedCapture() as capture:
                    self._control_step()
                self._graph = capture.graph
                return
            wp.capture_launch(self._graph)

    def forward(self) -> None:
        """Recompute kinematics and derived quantities (after writing qpos/qvel)."""
        with wp.ScopedDevice(self.wp_device):
            mjw.forward(self.m, self.d)

    def reset_worlds(self, mask: torch.Tensor) -> None:
        """Clear all data of the worlds in ``mask`` ``(N,)`` bool (qpos0, zero velocities, etc.)."""
        self.reset_mask.copy_(mask)
        with wp.ScopedDevice(self.wp_device):
            mjw.reset_data(self.m, self.d, reset=self._reset_mask)

    def sync(self) -> None:
        wp.synchronize_device(self.wp_device)
