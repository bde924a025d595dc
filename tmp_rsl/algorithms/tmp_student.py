"""TMPStudent: PPO + a discriminator on teacher-vs-student actions + an auxiliary head (paper II.C).

Notation: ``s`` = the last S=10 state frames (obs group ``disc_state``), ``a^t = pi^t(o, o^p)`` the
frozen teacher's deterministic action and ``a^s = mu_theta(o)`` the student's deterministic action
at the same (student-visited) state. The discriminator outputs a logit ``l(s, a)`` and
``D = sigmoid(l)`` = P(the action is the teacher's).

Discriminator (its own optimiser, updated on every mini-batch right after the student, Alg. 2)::

    L_disc = lambda_pred * [ BCE(l(s, a^t), 1) + BCE(l(s, a^s), 0) ]
           + lambda_grad * E_{x in teacher u student} ||d l / d x||^2
           + lambda_weight * sum_layers mean(W^2)

(``disc_grad_penalty_on="teacher"`` takes the penalty's expectation over the teacher samples only,
as AMP does with its reference data. The paper does not say which samples; the default keeps both.)

Cost: the discriminator's input is 2612 wide on the CASBOT SE (10 x 260 state + 12 action) and nearly all of its
FLOPs sit in the state part of the first layer. The update evaluates it once per mini-batch
(``Discriminator.state_projection``) and shares it between the teacher's and the student's
action (one batched pass for both) and the student's adversarial term, and takes the penalty
through the first layer's Gram matrix (``||W1^T g||^2 = g^T W1 W1^T g``) instead of forming the
2612-wide input gradient and its double backward. Both are exact rewrites (tested against the
plain formulation).

The paper writes ``lambda_weight ||theta_D||^2``; with lambda_weight = 0.5 the raw sum of squares of
~0.7M weights (hundreds) would swamp the BCE term (~0.7), so the L2 term uses each layer's mean
squared weight (O(1e-3..1e-2) at init): the same penalty shape at a scale where 0.5 is sane.

Student (one optimiser over actor, critic and aux head)::

    L_student = L_clip + lambda_v L_v - lambda_e L_e + lambda_aux L_aux + lambda_disc L_adv
    L_aux = mean_A (aux_head(o) - n(o^aux))^2        (aux_loss_reduction="mean")
          = sum_A  (aux_head(o) - n(o^aux))^2        ("sum": the paper's ||.||^2, A = 48 x "mean")
    n = running mean/std normalisation of the targets (aux_target_norm) or the identity
    L_adv = E[ softplus(-l(s, a^s)) ] = E[ -log D(s, a^s) ]

The paper lists ``L_disc`` inside ``L_student``; ``L_disc``'s student-dependent part is its
second BCE term, whose gradient with respect to the student pushes *away* from the teacher. The
consistent choice is the generator loss ``-log D(s, a^s)``: the student receives a real gradient
that makes its action look like the teacher's (switch: ``adversarial_actor_loss``).

Reward: ``r = r_task + disc_reward_coef * r_disc`` with ``r_disc = -log(1 - D(s, a^s)) =
softplus(l(s, a^s))``, which grows as the student looks teacher-like (the paper's
``softplus(-D(s))`` with D read as the *student* logit; switch: ``disc_reward``). ``a^s`` is the
deterministic action (``disc_reward_action="mean"``) or the sampled, executed one ("sampled": each
sample's own credit).

The rollout storage with the teacher's actions is ``tmp_rsl.algorithms.storage.TMPStorage``; the
update over static mini-batch buffers (``cuda_graph_update``: replayed as one CUDA graph) is
``tmp_rsl.algorithms.graph_update.GraphUpdateMixin``.
"""

from __future__ import annotations

from itertools import chain

import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from rsl_rl.modules import EmpiricalNormalization
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

from tmp_rsl.algorithms.graph_update import GraphUpdateMixin
from tmp_rsl.algorithms.ppo_loss import adam, autocast, ppo_minibatch_losses
from tmp_rsl.algorithms.storage import TMPStorage
from tmp_rsl.models import SymmetricMLPModel
from tmp_rsl.modules import AuxHead, Discriminator
from tmp_rsl.teacher import build_teacher


class TMPStudent(GraphUpdateMixin, PPO):
    """Teacher Motion Priors student algorithm (see the module docstring for the losses)."""

    def __init__(
        self,
        actor: MLPModel,
        critic: MLPModel,
        storage: TMPStorage,
        teacher: MLPModel,
        discriminator: Discriminator,
        aux_head: AuxHead,
        aux_obs_group: str = "aux",
        disc_obs_group: str = "disc_state",
        aux_loss_coef: float = 0.1,
        disc_loss_coef: float = 0.05,
        disc_pred_coef: float = 0.5,
        disc_grad_penalty_coef: float = 0.05,
        disc_weight_decay_coef: float = 0.5,
        disc_reward_coef: float = 2e-4,
        disc_learning_rate: float = 1e-3,
        disc_grad_penalty_on: str = "both",
        adversarial_actor_loss: bool = True,
        disc_reward: bool = True,
        aux_loss_reduction: str = "mean",
        aux_target_norm: bool = False,
        disc_reward_action: str = "mean",
        cuda_graph_update: bool = False,
        **ppo_kwargs,
    ) -> None:
        if disc_grad_penalty_on not in ("both", "teacher"):
            raise ValueError(f"disc_grad_penalty_on must be 'both' or 'teacher', got {disc_grad_penalty_on!r}")
        if aux_loss_reduction not in ("mean", "sum"):
            raise ValueError(f"aux_loss_reduction must be 'mean' or 'sum', got {aux_loss_reduction!r}")
        if disc_reward_action not in ("mean", "sampled"):
            raise ValueError(f"disc_reward_action must be 'mean' or 'sampled', got {disc_reward_action!r}")
        super().__init__(actor, critic, storage, **ppo_kwargs)
        self.disc_grad_penalty_on = disc_grad_penalty_on
        self.teacher = teacher.to(self.device).eval()
        for p in self.teacher.parameters():
            p.requires_grad_(False)
        self.discriminator = discriminator.to(self.device)
        self.aux_head = aux_head.to(self.device)
        self.aux_obs_group = aux_obs_group
        self.disc_obs_group = disc_obs_group
        self.aux_loss_coef = aux_loss_coef
        self.disc_loss_coef = disc_loss_coef
        self.disc_pred_coef = disc_pred_coef
        self.disc_grad_penalty_coef = disc_grad_penalty_coef
        self.disc_weight_decay_coef = disc_weight_decay_coef
        self.disc_reward_coef = disc_reward_coef
        self.adversarial_actor_loss = adversarial_actor_loss
        self.use_disc_reward = disc_reward
        self.aux_loss_reduction = aux_loss_reduction
        self.aux_target_norm = aux_target_norm
        self.disc_reward_action = disc_reward_action
        # running mean/std of the aux targets (so no target dominates L_aux by its units alone)
        aux_dim = [m for m in self.aux_head.head.modules() if isinstance(m, nn.Linear)][-1].out_features
        self.aux_normalizer = EmpiricalNormalization(aux_dim).to(self.device) if aux_target_norm else nn.Identity()
        self._init_graph_update(cuda_graph_update)
        capturable = self.graph_update_active
        # one optimiser for the student (actor + critic + aux head), one for the discriminator
        self.optimizer = adam(
            chain(self.actor.parameters(), self.critic.parameters(), self.aux_head.head.parameters()),
            self.learning_rate,
            self.device,
            capturable,
        )
        self.disc_optimizer = adam(self.discriminator.mlp.parameters(), disc_learning_rate, self.device, capturable)
        self.last_disc_reward = torch.zeros((), device=self.device)
        self._reward_sums = torch.zeros(2, device=self.device)
        """Sums over the rollout's steps of the mean weighted discriminator reward and of the mean
        |task reward| (``disc_reward_share`` in the update's log)."""

    # ------------------------------------------------------------------ rollout
    def act(self, obs: TensorDict) -> torch.Tensor:
        actions = super().act(obs)
        with torch.no_grad():
            self.transition.teacher_actions = self.teacher(obs)
            if self.use_disc_reward:
                scored = self.actor.output_mean if self.disc_reward_action == "mean" else actions
                logit = self.discriminator(obs[self.disc_obs_group], scored)
                self.transition.disc_reward = F.softplus(logit)
        return actions

    def process_env_step(self, obs, rewards, dones, extras) -> None:
        if self.use_disc_reward:
            r = self.transition.disc_reward
            self.last_disc_reward = r.mean()
            self._reward_sums += torch.stack([self.disc_reward_coef * self.last_disc_reward, rewards.abs().mean()])
            rewards = rewards + self.disc_reward_coef * r
        super().process_env_step(obs, rewards, dones, extras)

    # ------------------------------------------------------------------ losses
    def _actor_forward_keep_features(self, obs: TensorDict) -> None:
        """``actor(obs, stochastic_output=True)`` that keeps the shared first-layer features.

        Same computation as rsl-rl's ``MLPModel.forward`` (normaliser, MLP, distribution update),
        split after ``mlp[0:2]`` so the aux head reuses the features instead of recomputing the
        widest layer of the student. A ``SymmetricMLPModel`` actor runs its ``(2B)`` batch of the
        observations and their mirror images, and the aux head gets the first ``B`` rows' features
        (those of the observations themselves).
        """
        symmetric = isinstance(self.actor, SymmetricMLPModel)
        latent = self.actor.paired_latent(obs) if symmetric else self.actor.get_latent(obs)
        f = self.aux_head.first_layer(latent)
        x = f
        for layer in list(self.actor.mlp)[2:]:
            x = layer(x)
        if symmetric:
            x = self.actor.combine(x)
            f = f[: x.shape[0]]
        self.actor.distribution.update(x)
        self._shared_features = f

    def discriminator_loss(
        self,
        state: torch.Tensor,
        teacher_actions: torch.Tensor,
        student_actions: torch.Tensor,
        proj: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """``L_disc`` on one batch (inputs are detached data). Returns the loss and diagnostics.

        ``proj`` = ``discriminator.state_projection(state)`` when the caller has it already (the
        update computes it once per mini-batch for this loss and the student's adversarial term).
        """
        d = self.discriminator
        both = getattr(self, "disc_grad_penalty_on", "both") == "both"
        if proj is None:
            proj = d.state_projection(state)
        # teacher and student actions in one pass through the discriminator (same state, same weights)
        n = teacher_actions.shape[0]
        logits, z1 = d.logits_from_projection(torch.cat([proj, proj]), torch.cat([teacher_actions, student_actions]))
        l_t, l_s = logits[:n], logits[n:]
        pred = F.binary_cross_entropy_with_logits(l_t, torch.ones_like(l_t)) + F.binary_cross_entropy_with_logits(
            l_s, torch.zeros_like(l_s)
        )
        if both:
            grad_pen = d.input_grad_sq_norm(logits, z1).mean()
        else:  # AMP's practice: penalise the gradient at the reference (teacher) samples only
            grad_pen = d.input_grad_sq_norm(l_t, z1)[:n].mean()
        weight = d.weight_sq_mean()
        loss = (
            self.disc_pred_coef * pred + self.disc_grad_penalty_coef * grad_pen + self.disc_weight_decay_coef * weight
        )
        info = {
            "disc_pred": pred.detach(),
            "disc_grad_pen": grad_pen.detach(),
            "disc_weight": weight.detach(),
            "disc_acc_teacher": (l_t > 0).float().mean().detach(),
            "disc_acc_student": (l_s < 0).float().mean().detach(),
            "disc_D_teacher": torch.sigmoid(l_t).mean().detach(),
            "disc_D_student": torch.sigmoid(l_s).mean().detach(),
        }
        return loss, info

    def aux_loss(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """``L_aux`` of predictions ``pred (B, A)`` against raw targets ``target (B, A)`` (scalar)."""
        err = (pred.float() - self.aux_normalizer(target)).square()
        # "sum": the paper's E_t ||o_hat - o||^2; "mean": averaged over the A targets as well
        return err.sum(-1).mean() if self.aux_loss_reduction == "sum" else err.mean()

    def _minibatch_step(self, batch) -> tuple[list[str], torch.Tensor]:
        """One student step and one discriminator step on ``batch`` (Algorithm 2).

        Returns the names and the stacked values ``(K,)`` of the logged terms. No host syncs, so the
        whole step can be captured as a CUDA graph (``cuda_graph_update``).
        """
        obs = batch.observations
        with autocast(self):
            ppo = ppo_minibatch_losses(self, batch, actor_forward=self._actor_forward_keep_features)
            mean_actions, value_loss, surrogate, entropy = ppo.mean_actions, ppo.value_loss, ppo.surrogate, ppo.entropy
            aux_pred = self.aux_head.head(self._shared_features)  # the actor's own first-layer output
            aux_loss = self.aux_loss(aux_pred, obs[self.aux_obs_group])
            state = obs[self.disc_obs_group]
            # the state part of the discriminator's first layer, shared by the adversarial term
            # (detached: no discriminator gradients from the student loss) and the disc step
            proj = self.discriminator.state_projection(state)
            if self.adversarial_actor_loss:
                adv_logit, _ = self.discriminator.logits_from_projection(
                    proj.detach(), mean_actions, detach_params=True
                )
                adv_loss = F.softplus(-adv_logit.float()).mean()
            else:
                adv_loss = torch.zeros((), device=self.device)
            loss = ppo.loss(self) + self.aux_loss_coef * aux_loss + self.disc_loss_coef * adv_loss
        self.optimizer.zero_grad()
        loss.backward()
        if self.is_multi_gpu:
            self.reduce_parameters()
        nn.utils.clip_grad_norm_(chain(self.actor.parameters(), self.aux_head.head.parameters()), self.max_grad_norm)
        nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
        self.optimizer.step()

        # discriminator step on the same mini-batch
        with autocast(self):
            d_loss, info = self.discriminator_loss(
                state, batch.teacher_actions, mean_actions.detach().float(), proj=proj
            )
        self.disc_optimizer.zero_grad()
        d_loss.backward()
        if self.is_multi_gpu:
            self.reduce_discriminator()
        nn.utils.clip_grad_norm_(self.discriminator.mlp.parameters(), self.max_grad_norm)
        self.disc_optimizer.step()

        with torch.no_grad():
            terms = {
                "value": value_loss,
                "surrogate": surrogate,
                "entropy": entropy,
                "aux": aux_loss,
                "adversarial": adv_loss,
                "disc": d_loss,
                "action_gap": torch.linalg.vector_norm(mean_actions - batch.teacher_actions, dim=-1).mean(),
                **info,
            }
            return list(terms), torch.stack([v.float() for v in terms.values()])

    def _update_keys(self) -> list[str]:
        """Observation groups the update reads (the mini-batches gather only these)."""
        return sorted({*self.actor.obs_groups, *self.critic.obs_groups, self.aux_obs_group, self.disc_obs_group})

    def _normalizers(self) -> list[nn.Module]:
        mods = [self.actor.obs_normalizer, self.critic.obs_normalizer, self.discriminator.state_normalizer]
        return [m for m in mods if hasattr(m, "_std")]

    def update(self) -> dict[str, float]:
        keys = self._update_keys()
        if self.aux_target_norm:  # this rollout's targets join the statistics before the update uses them
            m = self.aux_normalizer
            std = m._std
            m.update(self.storage.observations[self.aux_obs_group].flatten(0, 1))
            std.copy_(m._std)  # the same buffer a captured step reads
            m._std = std
        if self.graph_update_active or self.cuda_graph_update_eager:
            names, sums = self._update_static(keys, capture=self.graph_update_active)
        else:
            names, sums = [], None
            for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs, keys=keys):
                names, step = self._minibatch_step(batch)
                sums = step if sums is None else sums + step

        # rsl-rl's normalisers assign a new ``_std`` tensor on update; a captured step reads the
        # old one, so the new values are copied into it (and it stays the buffer)
        std_before = [(m, m._std) for m in self._normalizers()]
        flat_obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(flat_obs)
        self.critic.update_normalization(flat_obs)
        self.discriminator.state_normalizer.update(flat_obs[self.disc_obs_group])
        for m, t in std_before:
            if m._std is not t:
                t.copy_(m._std)
                m._std = t
        n = self.num_learning_epochs * self.num_mini_batches
        means = (sums / n).tolist() if sums is not None else []  # one host sync for all terms
        out = dict(zip(names, means, strict=True))
        out["disc_reward"] = float(self.last_disc_reward)
        if self.use_disc_reward:  # the weighted discriminator reward over |task reward| in this rollout
            disc, task = self._reward_sums.tolist()
            out["disc_reward_share"] = disc / max(task, 1e-12)
            self._reward_sums.zero_()
        self.storage.clear()
        return out

    # ------------------------------------------------------------------ state
    def train_mode(self) -> None:
        super().train_mode()
        self.aux_head.train()
        self.discriminator.train()
        self.teacher.eval()

    def eval_mode(self) -> None:
        super().eval_mode()
        self.aux_head.eval()
        self.discriminator.eval()

    def save(self) -> dict:
        d = super().save()
        d["aux_head_state_dict"] = self.aux_head.head.state_dict()
        if self.aux_target_norm:
            d["aux_normalizer_state_dict"] = self.aux_normalizer.state_dict()
        d["discriminator_state_dict"] = self.discriminator.state_dict()
        d["disc_optimizer_state_dict"] = self.disc_optimizer.state_dict()
        return d

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        self._release_graph()  # optimiser state tensors are replaced: capture again
        it = super().load(loaded_dict, load_cfg, strict)
        if "aux_head_state_dict" in loaded_dict and (load_cfg is None or load_cfg.get("aux", True)):
            self.aux_head.head.load_state_dict(loaded_dict["aux_head_state_dict"], strict=strict)
            if self.aux_target_norm and "aux_normalizer_state_dict" in loaded_dict:
                self.aux_normalizer.load_state_dict(loaded_dict["aux_normalizer_state_dict"])
        if "discriminator_state_dict" in loaded_dict and (load_cfg is None or load_cfg.get("discriminator", True)):
            self.discriminator.load_state_dict(loaded_dict["discriminator_state_dict"], strict=strict)
            if "disc_optimizer_state_dict" in loaded_dict:
                self.disc_optimizer.load_state_dict(loaded_dict["disc_optimizer_state_dict"])
        return it

    def broadcast_parameters(self) -> None:
        super().broadcast_parameters()
        for model in (self.aux_head.head, self.discriminator):
            for t in model.state_dict().values():
                torch.distributed.broadcast(t, src=0)

    def reduce_parameters(self) -> None:
        """All-reduce student gradients, including the aux head (ours, not rsl-rl's)."""
        from rsl_rl.utils import reduce_gradients_in_buckets

        params = chain(self.actor.parameters(), self.critic.parameters(), self.aux_head.head.parameters())
        reduce_gradients_in_buckets(params, self.gpu_world_size, self.grad_reduce_bucket_mb)

    def reduce_discriminator(self) -> None:
        """All-reduce (average) the discriminator's gradients over ranks (ours, not rsl-rl's)."""
        from rsl_rl.utils import reduce_gradients_in_buckets

        reduce_gradients_in_buckets(
            self.discriminator.mlp.parameters(), self.gpu_world_size, self.grad_reduce_bucket_mb
        )

    # ------------------------------------------------------------------ construction (rsl-rl hook)
    @staticmethod
    def construct_algorithm(obs: TensorDict, env, cfg: dict, device: str) -> TMPStudent:
        """Build student actor/critic, frozen teacher, discriminator, aux head and storage.

        ``cfg["teacher"]`` = ``{"actor": <teacher actor cfg>, "obs_groups": [...], "state_dict": {...}}``
        (``tmp_rsl.teacher.load_teacher_spec`` fills it from a teacher run).
        """
        alg_class, alg_cfg = resolve_class(cfg["algorithm"])
        actor_class, actor_cfg = resolve_class(cfg["actor"])
        critic_class, critic_cfg = resolve_class(cfg["critic"])
        teacher = build_teacher(obs, cfg, ["actor", "critic"], env.num_actions, device, "TMPStudent")
        for g in (alg_cfg.get("aux_obs_group", "aux"), alg_cfg.get("disc_obs_group", "disc_state")):
            if g not in obs:
                raise ValueError(f"TMPStudent needs the observation group {g!r}; the env provides {list(obs.keys())}")

        actor = actor_class(obs, cfg["obs_groups"], "actor", env.num_actions, **actor_cfg).to(device)
        critic = critic_class(obs, cfg["obs_groups"], "critic", 1, **critic_cfg).to(device)

        aux_dim = obs[alg_cfg.get("aux_obs_group", "aux")].shape[-1]
        aux_head = AuxHead(actor, aux_dim, alg_cfg.pop("aux_hidden_dims", [768]), actor_cfg.get("activation", "elu"))
        state_dim = obs[alg_cfg.get("disc_obs_group", "disc_state")].shape[-1]
        disc = Discriminator(
            state_dim,
            env.num_actions,
            alg_cfg.pop("disc_hidden_dims", [256, 256, 128]),
            actor_cfg.get("activation", "elu"),
        )
        storage = TMPStorage(env.num_envs, cfg["num_steps_per_env"], obs, [env.num_actions], device)
        return alg_class(
            actor, critic, storage, teacher, disc, aux_head, device=device, **alg_cfg, multi_gpu_cfg=cfg["multi_gpu"]
        )
