"""A training run from its options: resolved configs, run folder, env, runner and the learning loop.

``build(TrainOptions(...))`` is ``train.py`` without its flag parsing: it resolves the task, the
device (one GPU per rank under torchrun), the env and agent configs, the run folder and the
checkpoints to start from (a student's teacher: ``runs.teacher``), writes the run's ``config.json``
and returns the runner; ``learn`` then runs the iterations (with an optional critic warm-up and a
wall-clock limit).

``resume=True`` builds the env from the run's ``config.json`` (``cfg.records``), not from the task's
current defaults, so a run continues in the env it trained in; the agent config is the task's with
the update the run recorded (``cfg.records.update_from_record``) and its recorded ``agent.*``
``--set`` items replayed. The options' own ``overrides`` go on top of
both, and ``config.json`` is rewritten where the resolved config differs from the record.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import os
import re
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from runs import LOG_ROOT, RunError
from runs.make import env_dims, make_env, make_runner, pick_device, task_named
from runs.teacher import teacher_control, teacher_spec

if TYPE_CHECKING:
    from cfg import Task
    from cfg.agents import RunnerCfg
    from envs.config import EnvCfg

GPU_DEFAULTS = {"num_envs": 4096, "max_iterations": None, "levels": 20}
"""Full scale on CUDA (``max_iterations`` None: the agent config's)."""
CPU_DEFAULTS = {"num_envs": 8, "max_iterations": 3, "levels": 2}
"""A small default that finishes on a CPU-only machine."""

INIT_FROM_LOAD_CFG = {
    "actor": True,
    "critic": True,
    "optimizer": False,
    "iteration": False,
    "aux": False,
    "discriminator": False,
}
"""What ``init_from`` loads (``AtomicOnPolicyRunner.load`` drops the critic of actor-only packs)."""
RUN_NAME = re.compile(r"[A-Za-z0-9._-]+")
"""A run name: letters, digits, ``.``, ``_`` and ``-`` (no path separators), and not ``.`` or ``..``."""
RECORDED_SCHEDULE = ("save_interval", "keep_checkpoints", "keep_every")
"""Runner settings a flag sets (``--save_interval``, ...): a resume keeps the run's recorded ones."""


@dataclasses.dataclass
class TrainOptions:
    """What a training run is asked for: ``train.py``'s flags, one field each (None: the default)."""

    task: str
    num_envs: int | None = None
    max_iterations: int | None = None
    device: str | None = None
    seed: int = 0
    run_name: str | None = None
    resume: bool = False
    load_run: str | None = None
    checkpoint: str | None = None
    init_from: str | None = None
    critic_warmup: int = 0
    headless: bool = False
    teacher: str | None = None
    teacher_checkpoint: str | None = None
    terrain_levels: int | None = None
    log_root: str = str(LOG_ROOT)
    save_interval: int | None = None
    keep_checkpoints: int | None = None
    keep_every: int | None = None
    time_limit_min: float | None = None
    distributed: bool = False
    tf32: bool | None = None
    cuda_graph_update: bool | None = None
    mixed_precision: bool | None = None
    overrides: list[str] = dataclasses.field(default_factory=list)
    """``--set`` items (``env.<path>=VALUE`` / ``agent.<path>=VALUE``), applied in order."""


class Built(NamedTuple):
    """What ``build`` returns: the runner (its env is ``runner.env``), the run folder, the iterations to run."""

    runner: Any
    log_dir: Path
    iterations: int


def check_run_name(name: str | None) -> None:
    """``RunError`` unless ``name`` (None: a time stamp) is a plain run name (``RUN_NAME``): a run
    folder always lies directly under ``<log_root>/<task>/``."""
    if name is not None and (not RUN_NAME.fullmatch(name) or name in (".", "..")):
        raise RunError(
            f"--run_name {name!r}: a run name is letters, digits, '.', '_' and '-' (no path), "
            "and not '.' or '..'; --log_root chooses where runs go"
        )


def distributed_setup(
    distributed: bool, device: str | None, resume: bool, run_name: str | None
) -> tuple[int, int, int]:
    """``(rank, world_size, local_rank)`` from torchrun's env vars, checked against ``distributed``.

    Single process: ``(0, 1, 0)``. Distributed, each rank gets device ``cuda:LOCAL_RANK``, seed
    ``seed + rank`` and env offset ``rank * num_envs`` (terrain columns spread over ranks); rsl-rl's
    runner then joins the NCCL process group and all-reduces the gradients.
    """
    import torch

    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    if world > 1 and not distributed:
        raise RunError(f"WORLD_SIZE={world} is set (torchrun?): pass --distributed to train on several GPUs")
    if not distributed:
        return 0, 1, 0
    if not torch.cuda.is_available():
        raise RunError("--distributed needs CUDA GPUs (NCCL); this machine has none")
    if local >= torch.cuda.device_count():
        raise RunError(f"LOCAL_RANK={local} but only {torch.cuda.device_count()} GPU(s) are visible")
    if device not in (None, f"cuda:{local}"):
        raise RunError(f"--device {device} conflicts with LOCAL_RANK={local} (leave --device out)")
    if not resume and not run_name:
        raise RunError("--distributed needs --run_name (all ranks must agree on the run folder)")
    return rank, world, local


def resume_dir(load_run: str, task_dir: Path) -> Path:
    """The run folder ``load_run`` names: a folder path as given, else a run name under ``task_dir``."""
    return Path(load_run) if Path(load_run).is_dir() else task_dir / load_run


def recorded_config(opts: TrainOptions, task_dir: Path, task: str) -> dict:
    """The ``config.json`` of the run a resume continues (``{}`` for a new run, or where the run
    folder is missing: ``run_folder`` then names what is wrong). A folder whose record cannot be
    read, or that was trained as another task, raises ``RunError``."""
    if not opts.resume or not opts.load_run or not resume_dir(opts.load_run, task_dir).is_dir():
        return {}
    from cfg.records import RecordError, read_record

    try:
        recorded = read_record(resume_dir(opts.load_run, task_dir))
    except RecordError as e:
        raise RunError(f"--load_run {opts.load_run}: {e}") from e
    if recorded.get("task", task) != task:
        raise RunError(f"--load_run {opts.load_run}: the run was trained as {recorded.get('task')!r}, not {task!r}")
    return recorded


def base_env_cfg(opts: TrainOptions, task: Task, recorded: dict, defaults: dict, task_dir: Path) -> EnvCfg:
    """The env config of this run before its ``--set`` items: a resumed run's recorded env (its
    own env count and terrain grid included: a CPU resume of a 20-level run keeps its 20 levels),
    else the task's with the device's defaults; then ``num_envs`` / ``terrain_levels`` where given."""
    if recorded:
        from cfg.records import RecordError, env_from_record

        source = str(resume_dir(opts.load_run, task_dir) / "config.json")
        try:
            env_cfg = env_from_record(recorded["env"], task.env_cfg(), source=source)
        except RecordError as e:
            raise RunError(str(e)) from e
    else:
        env_cfg = task.env_cfg()
        env_cfg.num_envs = defaults["num_envs"]
        env_cfg.terrain.num_levels = min(defaults["levels"], env_cfg.terrain.num_levels)
    if opts.num_envs is not None:
        env_cfg.num_envs = opts.num_envs
    if opts.terrain_levels is not None:
        if opts.terrain_levels < 1:
            raise RunError(f"--terrain_levels must be >= 1, got {opts.terrain_levels}")
        env_cfg.terrain.num_levels = opts.terrain_levels
    return env_cfg


def apply_sets(opts: TrainOptions, task: Task, env_cfg: EnvCfg, recorded: dict) -> tuple[RunnerCfg, list[str]]:
    """The agent config and the run's ``--set`` items: the task's agent config with, for a resumed
    run, the update it recorded (``cfg.records.update_from_record``: algorithm and action noise, so
    a changed task default does not change a run under way) and the record's ``agent.*`` items
    replayed, then ``opts.overrides`` on env and agent (a later item wins).
    Returns ``(agent_cfg, items)``, the record's items followed by this command's in canonical form."""
    from cfg.overrides import OverrideError, apply_overrides
    from cfg.records import RecordError, update_from_record

    agent_cfg = task.agent_cfg()
    if recorded.get("agent"):
        try:
            update_from_record(recorded["agent"], agent_cfg, source=f"--load_run {opts.load_run}: config.json")
        except RecordError as e:
            raise RunError(str(e)) from e
    trained = [o for o in recorded.get("overrides", []) if o.startswith("agent.")]
    try:
        apply_overrides({"agent": agent_cfg}, trained)
    except OverrideError as e:
        raise RunError(f"--load_run {opts.load_run}: its recorded --set no longer applies: {e}") from e
    try:
        items = list(recorded.get("overrides", [])) + apply_overrides(
            {"env": env_cfg, "agent": agent_cfg}, opts.overrides
        )
        agent_cfg.to_dict()  # validates combinations (symmetry_cfg on a non-PPO algorithm, ...)
    except (OverrideError, ValueError) as e:
        raise RunError(str(e)) from e
    if env_cfg.num_envs < 1:
        raise RunError(f"--num_envs must be >= 1, got {env_cfg.num_envs}")
    return agent_cfg, items


def iteration_count(opts: TrainOptions, defaults: dict, agent_cfg: RunnerCfg) -> int:
    """Iterations to run (``max_iterations``, else the device's default, else the agent config's),
    with the checks of the schedule flags (time limit, critic warm-up, ``init_from`` with ``resume``)."""
    iterations = (
        opts.max_iterations
        if opts.max_iterations is not None
        else (defaults["max_iterations"] or agent_cfg.max_iterations)
    )
    if iterations < 1:
        raise RunError(f"--max_iterations must be >= 1, got {iterations}")
    if opts.time_limit_min is not None and opts.time_limit_min <= 0:
        raise RunError(f"--time_limit_min must be > 0, got {opts.time_limit_min}")
    if opts.critic_warmup < 0:
        raise RunError(f"--critic_warmup must be >= 0, got {opts.critic_warmup}")
    if opts.init_from and opts.resume:
        raise RunError("--init_from starts a new run; --resume continues one: use one of them")
    return iterations


def init_checkpoint(init_from: str | None) -> Path | None:
    """The checkpoint ``init_from`` names (a run folder's latest, or the file), None without one."""
    if not init_from:
        return None
    from tmp_rsl.teacher import TeacherError, latest_checkpoint

    p = Path(init_from)
    if not p.exists():
        raise RunError(f"--init_from {init_from}: no such run folder or checkpoint")
    try:
        return latest_checkpoint(p) if p.is_dir() else p
    except TeacherError as e:
        raise RunError(str(e).replace("teacher run", "--init_from run")) from e


def apply_switches(opts: TrainOptions, task: Task, agent_cfg: RunnerCfg, recorded: dict) -> None:
    """Per-run switches into ``agent_cfg``: the checkpoint schedule (``save_interval``,
    ``keep_checkpoints``, ``keep_every``) and the algorithm's. A resume keeps the values the run
    recorded (its config.json) unless the option is given again; a switch the task's algorithm does
    not have, or a deterministic-evaluation schedule out of range (``eval_*``), raises ``RunError``."""
    recorded_agent = recorded.get("agent") or {}
    for field, flag, low in (("save_interval", "--save_interval", 1), ("keep_checkpoints", "--keep_checkpoints", 0)):
        value = getattr(opts, field)
        if value is not None and value < low:
            raise RunError(f"{flag} must be >= {low}, got {value}")
    if opts.keep_every is not None and opts.keep_every < 0:
        raise RunError(f"--keep_every must be >= 0, got {opts.keep_every}")
    this_sets = {o.split("=", 1)[0].strip() for o in opts.overrides}
    for field in RECORDED_SCHEDULE:
        value = getattr(opts, field)
        if value is None:
            if f"agent.{field}" in this_sets:  # this command's --set item decides
                continue
            value = recorded_agent.get(field)
            if recorded_agent and field == "keep_checkpoints" and field not in recorded_agent:
                value = 0  # a run recorded before pruning existed kept every checkpoint: it still does
            if not isinstance(value, int) or isinstance(value, bool):
                continue  # a new run, or a record from before the setting: the config's
        setattr(agent_cfg, field, value)
    for flag, value, field, owner in (
        ("--cuda_graph_update", opts.cuda_graph_update, "cuda_graph_update", "the TMP student's update"),
        ("--mixed_precision", opts.mixed_precision, "use_mixed_precision", "PPO-family updates"),
    ):
        if value is None:  # a resume already has the run's own (update_from_record), a new run the task's
            continue
        if not hasattr(agent_cfg.algorithm, field):
            raise RunError(f"{flag} applies to {owner}, not to task {task.name}")
        setattr(agent_cfg.algorithm, field, value)
    from tmp_rsl.runners import check_eval_cfg

    try:  # the deterministic evaluation's schedule (checked again by the runner)
        check_eval_cfg({k: getattr(agent_cfg, k) for k in ("eval_interval", "eval_steps", "eval_warmup")})
    except ValueError as e:
        raise RunError(str(e)) from e


def run_folder(opts: TrainOptions, task_dir: Path, rank: int) -> tuple[Path, Path | None]:
    """``(log_dir, resume_checkpoint)``: the resumed run's folder and checkpoint, or a new folder
    (``run_name``, else a time stamp) that must not hold anything yet (checked on rank 0)."""
    if opts.resume:
        if not opts.load_run:
            raise RunError("--resume needs --load_run RUN")
        log_dir = resume_dir(opts.load_run, task_dir)
        if not log_dir.is_dir():
            raise RunError(f"--load_run {opts.load_run}: no run folder {log_dir}")
        from tmp_rsl.teacher import TeacherError, latest_checkpoint

        try:
            ckpt = log_dir / opts.checkpoint if opts.checkpoint else latest_checkpoint(log_dir)
        except TeacherError as e:
            raise RunError(str(e).replace("teacher run", "run")) from e
        if not ckpt.is_file():
            raise RunError(f"checkpoint {ckpt} not found")
        return log_dir, ckpt
    stamp = _dt.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    log_dir = task_dir / (opts.run_name or stamp)
    if rank == 0 and log_dir.exists() and any(log_dir.iterdir()):
        raise RunError(f"run folder {log_dir} exists already: choose another --run_name or --resume")
    return log_dir, None


def set_tf32(on: bool) -> None:
    """TF32 tensor-core matmuls for float32 on CUDA (no effect on the CPU)."""
    import torch

    torch.backends.cuda.matmul.allow_tf32 = on
    torch.backends.cudnn.allow_tf32 = on


def check_symmetry(env: Any, train_cfg: dict, agent_cfg: RunnerCfg) -> None:
    """Where the mirror loss or the symmetric actor is on, the env must meet the mirror's assumptions."""
    for on, key in (
        (train_cfg["algorithm"].get("symmetry_cfg"), "agent.algorithm.symmetry_cfg"),
        (agent_cfg.symmetric_actor.enabled, "agent.symmetric_actor"),
    ):
        if on:
            from envs.mdp.symmetry import check_env

            try:
                check_env(env)
            except ValueError as e:
                raise RunError(f"{key}: {e}") from e
    if agent_cfg.symmetric_actor.enabled:
        # the symmetric actor's mirror is resolved by name (envs.mdp.symmetry.mirror_group), i.e. the
        # default robot's: another robot or observation layout would be mirrored wrongly
        from envs.mdp.symmetry import default_mirror, mirror_of

        mine, default = mirror_of(env), default_mirror()
        if mine.joint_map != default.joint_map or {g: [t.tolist() for t in v] for g, v in mine.frames.items()} != {
            g: [t.tolist() for t in v] for g, v in default.frames.items()
        }:
            raise RunError(
                "agent.symmetric_actor mirrors the default robot's observations; this env's robot or layout differs "
                "(point agent.symmetric_actor at this robot's Mirror, docs/robots.md)"
            )


def run_record(
    task: Task, device: str, train_cfg: dict, env: Any, env_cfg: EnvCfg, items: list[str], world: int, tf32: bool
) -> dict:
    """The run's ``config.json``: task, device, resolved agent and env configs, observation widths,
    the ``--set`` items, world size and TF32. A student's teacher appears as its checkpoint path
    (``teacher``) and its actor's class and observation groups (``teacher_spec``, enough to build the
    frozen teacher of a rollout where the checkpoint is not at hand: ``runs.loading.rollout_teacher``)."""
    from cfg.overrides import jsonable

    teacher = train_cfg.get("teacher") or {}
    return {
        "task": task.name,
        "device": device,
        "agent": {k: v for k, v in train_cfg.items() if k != "teacher"},
        "teacher": teacher.get("path"),
        "teacher_spec": {k: teacher[k] for k in ("actor", "obs_groups")} if teacher else None,
        "env": jsonable(dataclasses.asdict(env_cfg)),
        "obs_dims": env_dims(env),
        "num_actions": env.num_actions,
        "overrides": items,
        "world_size": world,
        "tf32": tf32,
    }


def load_weights(runner: Any, init_ckpt: Path | None, resume_ckpt: Path | None, device: str) -> None:
    """``init_ckpt``: its networks only (a new run keeps its own iteration count, optimiser and
    curricula); ``resume_ckpt``: the whole state, env curricula included, and the next iteration."""
    from tmp_rsl.checkpoints import CheckpointError

    if init_ckpt is not None:
        try:
            runner.load(str(init_ckpt), load_cfg=INIT_FROM_LOAD_CFG, map_location=device)
        except CheckpointError as e:
            raise RunError(f"cannot start from it: {e}") from e
        except Exception as e:
            raise RunError(f"cannot start from {init_ckpt}: {type(e).__name__}: {one_line(e)}") from e
        print(f"weights from {init_ckpt}")
    if resume_ckpt is not None:
        try:
            runner.load(str(resume_ckpt), restore_env=True)
        except CheckpointError as e:
            raise RunError(f"cannot resume from it: {e}") from e
        except Exception as e:
            raise RunError(f"cannot resume from {resume_ckpt}: {type(e).__name__}: {one_line(e)}") from e
        runner.current_learning_iteration += 1


def one_line(e: BaseException) -> str:
    """An exception's message on one line (torch's ``load_state_dict`` errors span several)."""
    return " ".join(str(e).split())


def build(opts: TrainOptions) -> Built:
    """Resolve task, device, configs, run folder, env and runner; write the run's ``config.json``.

    Every bad option raises ``RunError`` before the env is built where it can be told from the
    options alone. Rank 0 alone writes the record, logs and checkpoints.
    """
    task = task_named(opts.task)
    check_run_name(opts.run_name)
    rank, world, local = distributed_setup(opts.distributed, opts.device, opts.resume, opts.run_name)
    device = f"cuda:{local}" if opts.distributed else pick_device(opts.device)
    defaults = GPU_DEFAULTS if device.startswith("cuda") else CPU_DEFAULTS
    task_dir = Path(opts.log_root) / task.name
    recorded = recorded_config(opts, task_dir, task.name)
    env_cfg = base_env_cfg(opts, task, recorded, defaults, task_dir)
    env_cfg.seed = opts.seed + rank
    if task.needs_teacher and opts.teacher and not recorded:  # a new student: the teacher's servos and clock
        env_cfg.control, env_cfg.gait = teacher_control(opts, task)
    agent_cfg, items = apply_sets(opts, task, env_cfg, recorded)
    env_cfg.env_id_offset = rank * env_cfg.num_envs
    iterations = iteration_count(opts, defaults, agent_cfg)
    init_ckpt = init_checkpoint(opts.init_from)
    apply_switches(opts, task, agent_cfg, recorded)
    if task.needs_teacher and not opts.teacher:
        raise RunError(f"task {task.name} needs --teacher RUN (a run of {task.teacher_task})")
    log_dir, resume_ckpt = run_folder(opts, task_dir, rank)

    import torch

    torch.manual_seed(opts.seed + rank)
    tf32 = opts.tf32 if opts.tf32 is not None else bool(recorded.get("tf32", True))  # a resume keeps the run's
    set_tf32(tf32)
    try:
        env = make_env(task, env_cfg, device)
    except ValueError as e:
        raise RunError(f"invalid env config: {e}") from e
    agent_cfg.run_name = log_dir.name
    train_cfg = agent_cfg.to_dict()
    train_cfg["seed"] = opts.seed + rank
    check_symmetry(env, train_cfg, agent_cfg)
    if task.needs_teacher:
        train_cfg["teacher"] = teacher_spec(opts, task, env)
    from tmp_rsl.teacher import TeacherError

    # rank 0 alone writes logs and checkpoints (rsl-rl also disables the logger on the other ranks);
    # the run folder is made once the runner and its weights are ready: a failure leaves none behind
    try:
        runner = make_runner(task, env, train_cfg, str(log_dir) if rank == 0 else None, device)
    except TeacherError as e:  # a teacher checkpoint that does not fit its recorded actor
        raise RunError(str(e)) from e
    load_weights(runner, init_ckpt, resume_ckpt, device)
    if rank == 0:
        log_dir.mkdir(parents=True, exist_ok=True)
    if rank == 0:  # once the weights fit: a resume that fails leaves the record as it was
        # a resume records the config it now trains with where that differs from the record (new
        # --set items, flags, env size, fields the record lacked)
        from tmp_rsl.run_folder import write_record

        write_record(log_dir, run_record(task, device, train_cfg, env, env_cfg, items, world, tf32), recorded)
    if resume_ckpt is not None and opts.max_iterations is None:  # resume runs to the task's total, not total + more
        iterations = max(1, iterations - runner.current_learning_iteration)
    return Built(runner, log_dir, iterations)


def learn(runner: Any, iterations: int, critic_warmup: int = 0, time_limit_min: float | None = None) -> int:
    """Run ``iterations`` (the first ``critic_warmup`` with the actor frozen) within ``time_limit_min``
    minutes (the runner checkpoints before it stops); returns the iterations run.

    Episode lengths start random, also on resume: the env restarts every world, and synchronised
    episodes would time out together and bias the first iterations' episode statistics.
    """
    limit = time_limit_min * 60.0 if time_limit_min else None
    ran = 0
    t0 = time.monotonic()
    if critic_warmup:
        from tmp_rsl.runners import frozen_actor

        with frozen_actor(runner.alg):
            ran = runner.learn_for(min(critic_warmup, iterations), time_limit_s=limit, init_at_random_ep_len=True)
        print(f"critic warm-up: {ran} iterations with the actor frozen")
    if ran < iterations and (limit is None or time.monotonic() - t0 < limit):
        rest = None if limit is None else limit - (time.monotonic() - t0)
        ran += runner.learn_for(iterations - ran, time_limit_s=rest, init_at_random_ep_len=ran == 0)
    writer = runner.logger.writer
    if writer is not None and hasattr(writer, "close"):
        writer.close()  # flush the last TensorBoard events before the process ends
    return ran
