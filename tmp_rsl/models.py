"""Actor models of the baselines, as rsl-rl ``MLPModel`` subclasses (resolved by ``class_name``).

- :class:`EncoderMLPModel` — the original teacher-student framework (Lee et al. 2020, the paper's
  ref. [12]): an MLP encoder compresses some observation groups into a latent code ``z`` and the
  policy MLP acts on ``[direct groups, z]``. TS teacher: encoder on ``privileged``, policy on
  ``[policy, z]``; TS student: encoder on the ``policy`` history, policy on ``[policy, z_hat]``.
- :class:`ROAActor` — Regularized Online Adaptation (Fu et al. 2022, ref. [20]): a privileged
  encoder ``mu(privileged) -> z_priv`` and an adaptation module ``phi(policy history) -> z_hist``
  feed one policy MLP on ``[policy, z]``. ``z = z_priv`` while training (except the periodic
  adapted iterations, see ``tmp_rsl.algorithms.roa``) and ``z = z_hist`` in eval mode (deployment).
- :class:`SymmetricMLPModel` — not a baseline: an ``MLPModel`` that is left-right symmetric by
  construction, ``mean(o) = (f(o) + M_a f(M_o o)) / 2`` with the robot's mirror maps ``M_o``,
  ``M_a`` given as callables (``"module:function"``), so that this package needs no env code;
  :class:`MirrorTiedGaussianDistribution` ties its exploration std across the legs.

Both keep rsl-rl's contract: one observation normaliser over the concatenated groups, ``self.mlp``
as the policy head, a distribution for stochastic outputs, and ``as_jit()`` / ``as_onnx()``
exports that take the concatenated observation ``x`` (the deployable path, encoder included).
Imports torch, tensordict and rsl_rl only.
"""

from __future__ import annotations

import copy

import torch
import torch.nn as nn
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP, GaussianDistribution
from rsl_rl.utils import resolve_callable, unpad_trajectories
from tensordict import TensorDict
from torch.distributions import Normal


def _group_slices(obs: TensorDict, groups: list[str]) -> dict[str, slice]:
    out, start = {}, 0
    for g in groups:
        d = obs[g].shape[-1]
        out[g] = slice(start, start + d)
        start += d
    return out


class EncoderMLPModel(MLPModel):
    """``mlp([x_direct, encoder(x_encoded)])`` with ``x`` the normalised concatenation of the set's groups.

    Args (beyond ``MLPModel``'s):
        encoder_groups: groups fed to the encoder (must belong to the model's observation set).
        direct_groups: groups fed to the policy MLP directly (default: the set's other groups).
        encoder_dims: hidden widths of the encoder MLP.
        latent_dim: size of the latent code ``z``.
    """

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        encoder_groups: list[str] | tuple[str, ...] = ("privileged",),
        direct_groups: list[str] | tuple[str, ...] | None = None,
        encoder_dims: list[int] | tuple[int, ...] = (256, 128),
        latent_dim: int = 32,
        **kwargs,
    ) -> None:
        groups = list(obs_groups[obs_set])
        enc = list(encoder_groups)
        missing = [g for g in enc if g not in groups]
        if missing:
            raise ValueError(f"encoder_groups {missing} are not in the observation set {obs_set!r} ({groups})")
        direct = [g for g in groups if g not in enc] if direct_groups is None else list(direct_groups)
        slices = _group_slices(obs, groups)
        # plain attributes may be set before nn.Module.__init__ (MLPModel calls _get_latent_dim)
        self._direct_idx = [i for g in direct for i in range(slices[g].start, slices[g].stop)]
        self._enc_idx = [i for g in enc for i in range(slices[g].start, slices[g].stop)]
        self._latent_dim = latent_dim
        super().__init__(obs, obs_groups, obs_set, output_dim, **kwargs)
        self.encoder_groups, self.direct_groups = enc, direct
        self.register_buffer("direct_idx", torch.tensor(self._direct_idx, dtype=torch.long), persistent=False)
        self.register_buffer("enc_idx", torch.tensor(self._enc_idx, dtype=torch.long), persistent=False)
        act = kwargs.get("activation", "elu")
        self.encoder = MLP(len(self._enc_idx), latent_dim, list(encoder_dims), act)
        self.last_latent: torch.Tensor | None = None

    def _get_latent_dim(self) -> int:
        return len(self._direct_idx) + self._latent_dim

    def encode(self, obs: TensorDict) -> torch.Tensor:
        """Latent code ``z`` ``(B, latent_dim)`` of a batch."""
        x = self.obs_normalizer(torch.cat([obs[g] for g in self.obs_groups], dim=-1))
        return self.encoder(x[:, self.enc_idx])

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        x = self.obs_normalizer(torch.cat([obs[g] for g in self.obs_groups], dim=-1))
        z = self.encoder(x[:, self.enc_idx])
        self.last_latent = z
        return torch.cat([x[:, self.direct_idx], z], dim=-1)

    def as_jit(self) -> nn.Module:
        return _ExportEncoderModel(self)

    def as_onnx(self, verbose: bool) -> nn.Module:
        return _ExportEncoderModel(self)


class ROAActor(MLPModel):
    """Policy on ``[direct groups, z]`` with ``z = mu(privileged)`` (training) or ``phi(history)`` (eval).

    Args (beyond ``MLPModel``'s):
        priv_groups: groups of the privileged encoder ``mu``.
        hist_groups: groups of the adaptation module ``phi`` (the proprio history).
        direct_groups: groups fed to the policy MLP directly (default: ``hist_groups``).
        encoder_dims / adaptation_dims: hidden widths of ``mu`` / ``phi``; latent_dim: size of ``z``.
    """

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        priv_groups: list[str] | tuple[str, ...] = ("privileged",),
        hist_groups: list[str] | tuple[str, ...] = ("policy",),
        direct_groups: list[str] | tuple[str, ...] | None = None,
        encoder_dims: list[int] | tuple[int, ...] = (256, 128),
        adaptation_dims: list[int] | tuple[int, ...] = (256, 128),
        latent_dim: int = 32,
        **kwargs,
    ) -> None:
        groups = list(obs_groups[obs_set])
        for g in (*priv_groups, *hist_groups):
            if g not in groups:
                raise ValueError(f"ROAActor group {g!r} is not in the observation set {obs_set!r} ({groups})")
        direct = list(hist_groups) if direct_groups is None else list(direct_groups)
        slices = _group_slices(obs, groups)

        def idx(gs):
            return [i for g in gs for i in range(slices[g].start, slices[g].stop)]

        self._direct_idx, self._priv_idx, self._hist_idx = idx(direct), idx(priv_groups), idx(hist_groups)
        self._latent_dim = latent_dim
        super().__init__(obs, obs_groups, obs_set, output_dim, **kwargs)
        self.register_buffer("direct_idx", torch.tensor(self._direct_idx, dtype=torch.long), persistent=False)
        self.register_buffer("priv_idx", torch.tensor(self._priv_idx, dtype=torch.long), persistent=False)
        self.register_buffer("hist_idx", torch.tensor(self._hist_idx, dtype=torch.long), persistent=False)
        act = kwargs.get("activation", "elu")
        self.encoder = MLP(len(self._priv_idx), latent_dim, list(encoder_dims), act)
        self.adaptation = MLP(len(self._hist_idx), latent_dim, list(adaptation_dims), act)
        self.use_adapted = False
        """Act on ``z_hist`` in train mode too (the periodic adapted iterations); eval mode always does."""

    def _get_latent_dim(self) -> int:
        return len(self._direct_idx) + self._latent_dim

    def _normalized(self, obs: TensorDict) -> torch.Tensor:
        return self.obs_normalizer(torch.cat([obs[g] for g in self.obs_groups], dim=-1))

    def latents(self, obs: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
        """``(z_priv, z_hist)`` ``(B, latent_dim)`` each."""
        x = self._normalized(obs)
        return self.encoder(x[:, self.priv_idx]), self.adaptation(x[:, self.hist_idx])

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        x = self._normalized(obs)
        if self.use_adapted or not self.training:
            z = self.adaptation(x[:, self.hist_idx])
        else:
            z = self.encoder(x[:, self.priv_idx])
        return torch.cat([x[:, self.direct_idx], z], dim=-1)

    def as_jit(self) -> nn.Module:
        return _ExportROAModel(self)

    def as_onnx(self, verbose: bool) -> nn.Module:
        return _ExportROAModel(self)


def signed_permutation(mirrored_eye: torch.Tensor, what: str) -> tuple[torch.Tensor, torch.Tensor]:
    """``(perm, sign)`` ``(D,)`` with ``m(x) = x[..., perm] * sign`` from ``mirrored_eye = m(eye(D))``
    (row ``i`` is the image of the unit vector ``e_i``, so column ``j`` holds ``sign[j]`` at row
    ``perm[j]``). Raises ``ValueError`` where ``m`` is not a signed permutation or not its own inverse."""
    e = mirrored_eye.detach().to("cpu", torch.float64)
    d = e.shape[-1]
    perm = e.abs().argmax(dim=0)
    sign = e[perm, torch.arange(d)]
    rebuilt = torch.zeros_like(e)
    rebuilt[perm, torch.arange(d)] = sign
    if e.shape != (d, d) or not torch.equal(rebuilt, e) or not torch.equal(sign.abs(), torch.ones(d, dtype=e.dtype)):
        raise ValueError(f"the {what} mirror is not a signed permutation of its {d} entries")
    if not torch.equal(perm[perm], torch.arange(d)) or not torch.equal(sign * sign[perm], torch.ones(d, dtype=e.dtype)):
        raise ValueError(f"the {what} mirror is not its own inverse (mirroring twice must give the input back)")
    return perm, sign.float()


def mirror_pair(x: torch.Tensor, perm: torch.Tensor, sign: torch.Tensor) -> torch.Tensor:
    """``x (B, D)`` and its mirror image ``x[:, perm] * sign`` stacked ``(2B, D)``."""
    return torch.cat([x, x[:, perm] * sign], dim=0)


def mirror_mean(y_both: torch.Tensor, perm: torch.Tensor, sign: torch.Tensor) -> torch.Tensor:
    """``(y + M y_m) / 2`` ``(B, A)`` of ``y_both = [y; y_m] (2B, A)``, with ``M y = y[:, perm] * sign``."""
    half = y_both.shape[0] // 2  # slices, not chunk: torch.export (the ONNX export) keeps B symbolic
    y, y_m = y_both[:half], y_both[half:]
    return 0.5 * (y + y_m[:, perm] * sign)


class MirrorTiedGaussianDistribution(GaussianDistribution):
    """rsl-rl's ``GaussianDistribution`` with a mirror-symmetric std: action ``j`` samples with the mean
    of the learned std of ``j`` and of its mirror image's entry (``perm[j]``, the other leg's joint).

    With a symmetric mean (``SymmetricMLPModel``) the whole stochastic policy is then symmetric,
    ``pi(M_a a | M_o o) = pi(a | o)``: exploration, log-probabilities and entropy included, not only
    the deterministic (exported) action. Parameters and state-dict keys are the base class's
    (``std_param`` or ``log_std_param`` ``(A,)``), so checkpoints load both ways; a learned std
    that is already symmetric samples unchanged.

    Args (beyond ``GaussianDistribution``'s):
        action_mirror: ``"module:function"`` with ``function(a (..., A)) -> (..., A)``, a signed
            permutation (the signs do not enter a std).
    """

    def __init__(self, output_dim: int, action_mirror: str = "", **kwargs) -> None:
        super().__init__(output_dim, **kwargs)
        if not action_mirror:
            raise ValueError("MirrorTiedGaussianDistribution needs action_mirror ('module:function')")
        perm, _ = signed_permutation(resolve_callable(action_mirror)(torch.eye(output_dim)), "action")
        self.register_buffer("mirror_perm", perm, persistent=False)

    def update(self, mlp_output: torch.Tensor) -> None:
        """``Normal(mean = mlp_output (B, A), std = (s + s[perm]) / 2)``, ``s`` the std the base class
        reads from its parameter (clamped to ``std_range``, either ``std_type``)."""
        super().update(mlp_output)
        std = self.std
        self._distribution = Normal(mlp_output, 0.5 * (std + std[..., self.mirror_perm]))


class SymmetricMLPModel(MLPModel):
    """An ``MLPModel`` whose output is left-right symmetric by construction.

    With ``f`` the normalise-then-MLP map of ``MLPModel`` and ``M_o`` / ``M_a`` the mirror images of
    an observation / action, the model outputs ``g(o) = (f(o) + M_a f(M_o o)) / 2``, so
    ``g(M_o o) = M_a g(o)`` holds exactly for every weight (a symmetric robot's policy cannot learn a
    one-sided drift, e.g. an uncommanded turn). The two halves run as one batch of ``2B``; the
    parameters, state-dict keys and exports are ``MLPModel``'s, so an ``MLPModel`` checkpoint loads
    into it (its symmetrised policy) and back. The mean, i.e. the deterministic and exported policy,
    is symmetric; the exploration std is the distribution's (one learned value per joint with rsl-rl's
    ``GaussianDistribution``; tied across the legs with :class:`MirrorTiedGaussianDistribution`, as
    ``agent.symmetric_actor`` configures it).

    Args (beyond ``MLPModel``'s):
        obs_mirror: ``"module:function"`` with ``function(group: str, x (..., D)) -> (..., D)``, the
            mirror image of observation group ``group``; must be a signed permutation.
        action_mirror: ``"module:function"`` with ``function(a (..., A)) -> (..., A)``.
    """

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        obs_mirror: str = "",
        action_mirror: str = "",
        **kwargs,
    ) -> None:
        super().__init__(obs, obs_groups, obs_set, output_dim, **kwargs)
        if not obs_mirror or not action_mirror:
            raise ValueError("SymmetricMLPModel needs obs_mirror and action_mirror ('module:function' each)")
        if self.distribution is not None and self.distribution.input_dim != output_dim:
            raise ValueError(
                f"SymmetricMLPModel mirrors an MLP output of the action's width ({output_dim}); "
                f"{type(self.distribution).__name__} takes {self.distribution.input_dim}"
            )
        mirror_obs, mirror_act = resolve_callable(obs_mirror), resolve_callable(action_mirror)
        perms, signs, start = [], [], 0
        for g in self.obs_groups:
            d = obs[g].shape[-1]
            p, s = signed_permutation(mirror_obs(g, torch.eye(d)), f"observation group {g!r}")
            perms.append(p + start)
            signs.append(s)
            start += d
        a_perm, a_sign = signed_permutation(mirror_act(torch.eye(output_dim)), "action")
        self.register_buffer("obs_perm", torch.cat(perms), persistent=False)
        self.register_buffer("obs_sign", torch.cat(signs), persistent=False)
        self.register_buffer("act_perm", a_perm, persistent=False)
        self.register_buffer("act_sign", a_sign, persistent=False)

    def paired_latent(self, obs: TensorDict) -> torch.Tensor:
        """The MLP's input ``(2B, obs_dim)``: the normalised observation (``get_latent``) stacked over
        its mirror image's."""
        x = torch.cat([obs[g] for g in self.obs_groups], dim=-1)
        return self.obs_normalizer(mirror_pair(x, self.obs_perm, self.obs_sign))

    def combine(self, y_both: torch.Tensor) -> torch.Tensor:
        """``(y + M_a y_m) / 2`` ``(B, A)`` of the MLP's output ``(2B, A)`` on ``paired_latent``."""
        return mirror_mean(y_both, self.act_perm, self.act_sign)

    def forward(
        self,
        obs: TensorDict,
        masks: torch.Tensor | None = None,
        hidden_state=None,
        stochastic_output: bool = False,
    ) -> torch.Tensor:
        obs = unpad_trajectories(obs, masks) if masks is not None else obs
        out = self.combine(self.mlp(self.paired_latent(obs)))
        if self.distribution is not None:
            if stochastic_output:
                self.distribution.update(out)
                return self.distribution.sample()
            return self.distribution.deterministic_output(out)
        return out

    def as_jit(self) -> nn.Module:
        return _ExportSymmetricModel(self)

    def as_onnx(self, verbose: bool) -> nn.Module:
        return _ExportSymmetricModel(self)


class _ExportBase(nn.Module):
    """Deployable-model contract of rsl-rl's exports: deterministic output, ``reset``, ONNX names."""

    is_recurrent: bool = False

    def __init__(self, model: MLPModel, input_size: int) -> None:
        super().__init__()
        self.mlp = copy.deepcopy(model.mlp)
        if model.distribution is not None:
            self.deterministic_output = model.distribution.as_deterministic_output_module()
        else:
            self.deterministic_output = nn.Identity()
        self.input_size = input_size

    @torch.jit.export
    def reset(self) -> None:
        pass

    def get_dummy_inputs(self) -> tuple[torch.Tensor]:
        return (torch.zeros(1, self.input_size),)

    @property
    def input_names(self) -> list[str]:
        return ["obs"]

    @property
    def output_names(self) -> list[str]:
        return ["actions"]


class _ExportEncoderModel(_ExportBase):
    """Deployable ``EncoderMLPModel`` on the concatenated observation ``x (B, obs_dim)``."""

    def __init__(self, model: EncoderMLPModel) -> None:
        super().__init__(model, model.obs_dim)
        self.obs_normalizer = copy.deepcopy(model.obs_normalizer)
        self.encoder = copy.deepcopy(model.encoder)
        self.register_buffer("direct_idx", model.direct_idx.clone())
        self.register_buffer("enc_idx", model.enc_idx.clone())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.obs_normalizer(x)
        z = self.encoder(x[:, self.enc_idx])
        return self.deterministic_output(self.mlp(torch.cat([x[:, self.direct_idx], z], dim=-1)))


class _ExportSymmetricModel(_ExportBase):
    """Deployable ``SymmetricMLPModel`` on the concatenated observation ``x (B, obs_dim)``: the
    mirror maps travel as index buffers, so the exported file needs no Python callable."""

    def __init__(self, model: SymmetricMLPModel) -> None:
        super().__init__(model, model.obs_dim)
        self.obs_normalizer = copy.deepcopy(model.obs_normalizer)
        for name in ("obs_perm", "obs_sign", "act_perm", "act_sign"):
            self.register_buffer(name, getattr(model, name).clone())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        both = self.obs_normalizer(mirror_pair(x, self.obs_perm, self.obs_sign))
        return self.deterministic_output(mirror_mean(self.mlp(both), self.act_perm, self.act_sign))


class _ExportROAModel(_ExportBase):
    """Deployable ROA actor on the proprio history only: ``x (B, len(hist_idx))`` -> actions.

    The normaliser is sliced to the history columns, so the exported file needs no privileged input.
    The history groups must be the direct groups (the default), as on the robot.
    """

    def __init__(self, model: ROAActor) -> None:
        if model._direct_idx != model._hist_idx or model._hist_idx != list(range(len(model._hist_idx))):
            raise ValueError(
                "ROA export needs hist_groups == direct_groups as the leading groups (the deployable input)"
            )
        hist = model.hist_idx.cpu()
        super().__init__(model, len(hist))
        norm = model.obs_normalizer
        if isinstance(norm, nn.Identity):
            mean, std, eps = torch.zeros(len(hist)), torch.ones(len(hist)), 0.0
        else:
            mean, std, eps = norm._mean[0, hist].cpu(), norm._std[0, hist].cpu(), float(norm.eps)
        self.register_buffer("mean", mean.clone())
        self.register_buffer("scale", 1.0 / (std.clone() + eps))
        self.adaptation = copy.deepcopy(model.adaptation)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = (x - self.mean) * self.scale
        return self.deterministic_output(self.mlp(torch.cat([x, self.adaptation(x)], dim=-1)))
