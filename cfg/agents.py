"""rsl-rl agent configs (rsl-rl-lib 5.5.1 schema): the paper's network and algorithm tables.

- Teacher: actor [1440, 768, 512, 256, 128, 64] on 15x47 proprio + 3x213 privileged,
  critic [768, 256, 128] on 3x260 state; stock ``rsl_rl`` PPO.
- Student (TMP): actor [1440, 768, 256] on 15x47 noisy proprio, same critic, aux head [1440*, 768]
  -> 48, discriminator [256, 256, 128] on (10x260 state, 12 action); ``tmp_rsl`` TMPStudent.

Baselines of the paper's comparison (III.B; same env, same network scale, same seeds):

- Oracle: PPO, actor and critic on the noise-free state history (``critic`` group, 3x260).
- Baseline: asymmetric PPO, actor on the proprio history, critic on the state.
- TS: teacher = PPO with ``EncoderMLPModel`` (proprio history + latent of a privileged encoder),
  3000 iterations; student = ``TSStudent`` (rsl-rl Distillation + latent reconstruction).
- ROA: PPO with ``ROAActor`` + ``ROA`` (latent regularisation schedule, adaptation module,
  periodic adapted rollouts; see ``tmp_rsl.algorithms.roa``).

Algorithm table (the ``PPOCfg`` defaults): batch = num_envs x 24 steps, mini-batch = num_envs x 4
steps (6 mini-batches), lambda_v 1.0, lambda_e 0.001, lr 1e-3 (adaptive teacher / fixed student),
KL 0.01, clip 0.1, max grad norm 1.0, epochs 2 (teacher) / 4 (student), gamma 0.995, GAE lambda 0.95.
The runs that learn from scratch with PPO (teacher, oracle, baseline, TS teacher, ROA) train under
the field's update instead (:func:`walking_update`); the paper's table trains as
``casbot_teacher_paper``, and the students keep their own.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field


@dataclass
class SymmetryCfg:
    """rsl-rl's symmetry extension (``rsl_rl.extensions.Symmetry``; Mittal et al., ICRA 2024) with the
    CASBOT SE's left-right mirror (``envs.mdp.symmetry``). Not in the paper: off by default. Either
    switch turns it on: ``use_data_augmentation`` learns on every mini-batch and its mirror image;
    ``use_mirror_loss`` adds ``mirror_loss_coeff`` x MSE(actor(mirror(obs)), mirror(actor(obs))).
    Stock PPO only (teacher, oracle, baseline, TS teacher)."""

    use_data_augmentation: bool = False
    use_mirror_loss: bool = False
    mirror_loss_coeff: float = 0.0
    data_augmentation_func: str = "envs.mdp.symmetry:mirror_augment"

    @property
    def enabled(self) -> bool:
        return self.use_data_augmentation or self.use_mirror_loss


SYMMETRIC_ACTOR_ALGORITHMS = ("PPO", "tmp_rsl.algorithms:TMPStudent")
"""Algorithms whose actor passes go through the actor's ``forward`` (or, TMPStudent's update, through
``SymmetricMLPModel.paired_latent`` / ``combine``), so ``agent.symmetric_actor`` holds in them."""


@dataclass
class SymmetricActorCfg:
    """A left-right symmetric actor by construction (``tmp_rsl.models.SymmetricMLPModel``): the
    ``MLPModel`` actor's mean becomes ``(f(o) + M_a f(M_o o)) / 2`` with the CASBOT SE's mirror
    (``envs.mdp.symmetry``), during training and in the exports. Not in the paper: off by default;
    ``--set agent.symmetric_actor.enabled=true`` turns it on for the tasks with an ``MLPModel`` actor
    trained by stock PPO (teacher, oracle, baseline) or by ``TMPStudent`` (the TMP student: its aux
    head reads the first-layer features of the observations themselves); the ROA and TS tasks refuse
    it (their models and updates would bypass it). Unlike ``SymmetryCfg`` (a loss or an
    augmentation that pulls the policy towards symmetry) no weight can break it; it costs a second
    actor pass per forward (one batch of twice the size)."""

    enabled: bool = False
    obs_mirror_func: str = "envs.mdp.symmetry:mirror_group"
    action_mirror_func: str = "envs.mdp.symmetry:mirror_actions"
    tie_std: bool = True
    """The exploration std of each joint is the mean of its own learned value and its mirror joint's
    (``tmp_rsl.models.MirrorTiedGaussianDistribution``), so the stochastic policy is symmetric too;
    ``false``: rsl-rl's ``GaussianDistribution``, one free value per joint, so only the mean action
    is symmetric."""


@dataclass
class PPOCfg:
    class_name: str = "PPO"
    num_learning_epochs: int = 2
    num_mini_batches: int = 6  # 24 steps / 4 steps per mini-batch
    clip_param: float = 0.1
    gamma: float = 0.995
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.001
    learning_rate: float = 1e-3
    max_grad_norm: float = 1.0
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    use_clipped_value_loss: bool = True
    use_mixed_precision: bool = False
    """bfloat16 autocast of the update's forward passes and losses (rsl-rl's flag; also honoured by
    TMPStudent and ROA)."""
    symmetry_cfg: SymmetryCfg = field(default_factory=SymmetryCfg)
    """Left-right mirror augmentation / loss (not in the paper; off). Passed to rsl-rl only when on."""


@dataclass
class TMPStudentCfg(PPOCfg):
    class_name: str = "tmp_rsl.algorithms:TMPStudent"
    num_learning_epochs: int = 4
    schedule: str = "fixed"
    aux_loss_coef: float = 0.1  # lambda_aux
    disc_loss_coef: float = 0.05  # lambda_disc (adversarial term in the student loss)
    disc_pred_coef: float = 0.5  # lambda_pred
    disc_grad_penalty_coef: float = 0.05  # lambda_grad
    disc_weight_decay_coef: float = 0.5  # lambda_weight (applied to the mean squared weight, see TMPStudent)
    disc_reward_coef: float = 2e-4  # reward-table weight of r_disc
    disc_learning_rate: float = 1e-3
    disc_grad_penalty_on: str = "both"
    """Samples of the gradient penalty: "both" (teacher and student) or "teacher" (AMP's choice, cheaper)."""
    disc_hidden_dims: list[int] = field(default_factory=lambda: [256, 256, 128])
    aux_hidden_dims: list[int] = field(default_factory=lambda: [768])
    aux_obs_group: str = "aux"
    disc_obs_group: str = "disc_state"
    adversarial_actor_loss: bool = True
    """Student gets lambda_disc * softplus(-D(s, a_student)) through its deterministic action."""
    disc_reward: bool = True
    """Add disc_reward_coef * softplus(-D) ... see TMPStudent for the exact form."""
    disc_reward_action: str = "mean"
    """Action the rollout's discriminator reward scores: "mean" (the actor's deterministic action) or
    "sampled" (the executed action, so each sample gets its own credit)."""
    aux_loss_reduction: str = "mean"
    """L_aux over the A aux targets: "mean" (averaged) or "sum" (the paper's squared norm, A x larger)."""
    aux_target_norm: bool = False
    """Normalise the aux targets by their running mean/std before the loss (the head predicts z-scores)."""
    cuda_graph_update: bool = False
    """Experimental: capture the mini-batch step (student + discriminator, fused capturable Adam) as
    one CUDA graph and replay it over static mini-batch buffers (CUDA, one GPU, fixed learning rate
    only; elsewhere ignored). The static-buffer path is tested equal to the eager one on the CPU;
    on an H100 it captures and saves 5 % of the learning phase alone, and with
    ``use_mixed_precision`` the student iteration is 1.25x the teacher's under the paper's update (docs/results.md,
    "Throughput"). A capture that fails warns and the update goes on eagerly (same step, no graph)."""


@dataclass
class ROACfg(PPOCfg):
    class_name: str = "tmp_rsl.algorithms:ROA"
    priv_reg_coef_schedule: list[float] = field(default_factory=lambda: [0.0, 0.1, 2000.0, 3000.0])
    """(v0, v1, start, end): lambda_reg from v0 to v1 linearly between updates start and end."""
    dagger_update_freq: int = 20
    """Every n-th iteration rolls out (and updates) on the adapted latent z_hist."""
    adaptation_learning_rate: float = 1e-3


@dataclass
class TSStudentCfg:
    """rsl-rl ``Distillation`` arguments + the latent reconstruction weight (TS student phase)."""

    class_name: str = "tmp_rsl.algorithms:TSStudent"
    num_learning_epochs: int = 4
    num_mini_batches: int = 6
    learning_rate: float = 1e-3
    max_grad_norm: float = 1.0
    loss_type: str = "mse"
    latent_loss_coef: float = 1.0


def _gaussian(init_std: float = 1.0) -> dict:
    """rsl-rl's ``GaussianDistribution`` with a state-independent std. ``std_range`` is rsl-rl's own
    clamp, written out at its default (no bound) so that ``--set`` can reach it: e.g.
    ``--set agent.actor.distribution_cfg.std_range=[0.2,1.0]`` keeps the action noise between 0.2
    and 1.0 (unbounded, entropy 0.01 let it grow to 3.2 and the paper's 0.001 let it fall to 0.12 in
    GPU teacher runs: docs/paper_mapping.md, "Action noise")."""
    return {"class_name": "GaussianDistribution", "init_std": init_std, "std_type": "scalar", "std_range": [1e-6, 1e6]}


def _actor(hidden: list[int]) -> dict:
    return {
        "class_name": "MLPModel",
        "hidden_dims": hidden,
        "activation": "elu",
        "obs_normalization": True,
        "distribution_cfg": _gaussian(1.0),
    }


def _encoder_actor(hidden: list[int], encoder_groups: list[str], direct_groups: list[str] | None, std: float) -> dict:
    return {
        "class_name": "tmp_rsl.models:EncoderMLPModel",
        "hidden_dims": hidden,
        "activation": "elu",
        "obs_normalization": True,
        "encoder_groups": encoder_groups,
        "direct_groups": direct_groups,
        "encoder_dims": [256, 128],
        "latent_dim": 32,
        "distribution_cfg": _gaussian(std),
    }


def _roa_actor(hidden: list[int]) -> dict:
    return {
        "class_name": "tmp_rsl.models:ROAActor",
        "hidden_dims": hidden,
        "activation": "elu",
        "obs_normalization": True,
        "priv_groups": ["privileged"],
        "hist_groups": ["policy"],
        "encoder_dims": [256, 128],
        "adaptation_dims": [256, 128],
        "latent_dim": 32,
        "distribution_cfg": _gaussian(1.0),
    }


def _critic() -> dict:
    return {"class_name": "MLPModel", "hidden_dims": [768, 256, 128], "activation": "elu", "obs_normalization": True}


@dataclass
class RunnerCfg:
    """rsl-rl runner dict (``to_dict()`` is what ``OnPolicyRunner`` receives)."""

    num_steps_per_env: int = 24
    max_iterations: int = 3000
    save_interval: int = 50
    keep_checkpoints: int = 5
    """The run folder keeps this many newest ``model_<it>.pt`` checkpoints (0: every one)."""
    keep_every: int = 0
    """Also keep every checkpoint whose iteration is a multiple of this (0: none more)."""
    eval_interval: int = 100
    """Every this many iterations, at the first checkpoint from there on, the runner plays the
    deterministic policy (the actor's mean) for ``eval_steps`` env steps and logs the env's
    ``/health/`` scalars and the falls under ``Eval/`` (``tmp_rsl.runners.AtomicOnPolicyRunner.evaluate``);
    the training curves show the exploration noise's walk, this the mean action's. 0: never."""
    eval_steps: int = 100
    """Env steps of each deterministic evaluation (2 s at 50 Hz); they train nothing."""
    eval_warmup: int = 25
    """The first steps of an evaluation, not counted (the worlds leave the noise's motion)."""
    experiment_name: str = "casbot_teacher"
    run_name: str = ""
    logger: str = "tensorboard"
    check_for_nan: bool = False  # the env resets diverged worlds itself; this check syncs every step
    obs_groups: dict = field(default_factory=lambda: {"actor": ["policy", "privileged"], "critic": ["critic"]})
    algorithm: PPOCfg = field(default_factory=PPOCfg)
    actor: dict = field(default_factory=lambda: _actor([1440, 768, 512, 256, 128, 64]))
    critic: dict = field(default_factory=_critic)
    symmetric_actor: SymmetricActorCfg = field(default_factory=SymmetricActorCfg)
    # student phase only
    teacher: dict | None = None
    student: dict | None = None
    """Distillation students (TS) name their model here instead of ``actor``."""

    def to_dict(self) -> dict:
        d = asdict(self)
        if d["student"] is None:
            d.pop("student")
        sym_actor = d.pop("symmetric_actor")
        if sym_actor["enabled"]:
            actor_class = d["actor"].get("class_name")
            if d["algorithm"]["class_name"] not in SYMMETRIC_ACTOR_ALGORITHMS:
                raise ValueError(
                    "agent.symmetric_actor wraps the actor of stock PPO (teacher, oracle, baseline) or of "
                    f"TMPStudent; {d['algorithm']['class_name']} runs its own actor passes"
                )
            if actor_class != "MLPModel":
                raise ValueError(f"agent.symmetric_actor wraps an MLPModel actor; this task's actor is {actor_class}")
            d["actor"]["class_name"] = "tmp_rsl.models:SymmetricMLPModel"
            d["actor"]["obs_mirror"] = sym_actor["obs_mirror_func"]
            d["actor"]["action_mirror"] = sym_actor["action_mirror_func"]
            if sym_actor["tie_std"]:
                dist = d["actor"].get("distribution_cfg") or {}
                if dist.get("class_name") != "GaussianDistribution":
                    raise ValueError(
                        "agent.symmetric_actor.tie_std ties the std of rsl-rl's GaussianDistribution; this actor's "
                        f"distribution is {dist.get('class_name')} (set agent.symmetric_actor.tie_std=false)"
                    )
                dist["class_name"] = "tmp_rsl.models:MirrorTiedGaussianDistribution"
                dist["action_mirror"] = sym_actor["action_mirror_func"]
        alg = d["algorithm"]
        sym = alg.pop("symmetry_cfg", None)  # TSStudentCfg (distillation) has none
        if sym is not None and self.algorithm.symmetry_cfg.enabled:
            if alg["class_name"] != "PPO":
                raise ValueError(
                    f"agent.algorithm.symmetry_cfg: the mirror augmentation / loss is rsl-rl PPO's; "
                    f"{alg['class_name']} has its own update and would ignore it (turn symmetry_cfg off)"
                )
            if sym["use_mirror_loss"] and sym["mirror_loss_coeff"] <= 0.0:
                raise ValueError("agent.algorithm.symmetry_cfg.use_mirror_loss needs mirror_loss_coeff > 0")
            alg["symmetry_cfg"] = sym
        return copy.deepcopy(d)


WALKING_STD_RANGE = [0.05, 1.0]
"""Bounds of the action noise under :func:`walking_update` (the initial std is the upper bound)."""


def walking_update(cfg: RunnerCfg) -> RunnerCfg:
    """The PPO update of the default recipe (edits ``cfg`` in place and returns it): the field's
    values (legged_gym, Isaac Lab, mjlab) in place of the paper's table: clip 0.2 (paper 0.1), 5
    epochs (2) of 4 mini-batches (6), entropy bonus 0.01 (0.001), with the action noise bounded to
    ``WALKING_STD_RANGE`` (unbounded, entropy 0.01 let it grow to 3.2; the bound is kept learnable
    by ``tmp_rsl.runners.std_projection``).

    Measured on one H200, four teachers from scratch side by side on the full curriculum, 2048 envs
    each (``docs/ab_outcomes.md``, "The PPO update"): speed / command in training 0.30 at 698 iterations
    against 0.02 at 939 for the paper's update, ``tracking_lin_vel`` 1.40 against 1.10 of 2.0,
    episodes of 975 against 645 of 1000 steps; the entropy bonus and the bound alone, under the
    paper's clip and epochs, fell within ~2.5 s (episodes of ~120 steps at 874 iterations)."""
    alg = cfg.algorithm
    alg.clip_param, alg.num_learning_epochs, alg.num_mini_batches = 0.2, 5, 4
    alg.entropy_coef = 0.01
    cfg.actor["distribution_cfg"]["std_range"] = list(WALKING_STD_RANGE)
    return cfg


def teacher_runner_cfg() -> RunnerCfg:
    """The TMP teacher under the default recipe's update (:func:`walking_update`)."""
    return walking_update(RunnerCfg())


def student_runner_cfg() -> RunnerCfg:
    return RunnerCfg(
        max_iterations=10000,
        experiment_name="casbot_student",
        obs_groups={"actor": ["policy"], "critic": ["critic"], "teacher": ["policy", "privileged"]},
        algorithm=TMPStudentCfg(),
        actor=_actor([1440, 768, 256]),
    )


TEACHER_DIMS = [1440, 768, 512, 256, 128, 64]
STUDENT_DIMS = [1440, 768, 256]


def oracle_runner_cfg() -> RunnerCfg:
    return walking_update(
        RunnerCfg(
            max_iterations=10000,
            experiment_name="casbot_oracle",
            obs_groups={"actor": ["critic"], "critic": ["critic"]},
            actor=_actor(TEACHER_DIMS),
        )
    )


def baseline_runner_cfg() -> RunnerCfg:
    return walking_update(
        RunnerCfg(
            max_iterations=10000,
            experiment_name="casbot_baseline",
            obs_groups={"actor": ["policy"], "critic": ["critic"]},
            actor=_actor(STUDENT_DIMS),
        )
    )


def ts_teacher_runner_cfg() -> RunnerCfg:
    return walking_update(
        RunnerCfg(
            max_iterations=3000,
            experiment_name="casbot_ts_teacher",
            obs_groups={"actor": ["policy", "privileged"], "critic": ["critic"]},
            actor=_encoder_actor(TEACHER_DIMS, ["privileged"], None, 1.0),
        )
    )


def ts_student_runner_cfg() -> RunnerCfg:
    return RunnerCfg(
        max_iterations=10000,
        experiment_name="casbot_ts_student",
        obs_groups={"student": ["policy"], "teacher": ["policy", "privileged"]},
        algorithm=TSStudentCfg(),
        student=_encoder_actor(STUDENT_DIMS, ["policy"], ["policy"], 0.1),
    )


def roa_runner_cfg() -> RunnerCfg:
    return walking_update(
        RunnerCfg(
            max_iterations=10000,
            experiment_name="casbot_roa",
            obs_groups={"actor": ["policy", "privileged"], "critic": ["critic"]},
            algorithm=ROACfg(),
            actor=_roa_actor(STUDENT_DIMS),
        )
    )
