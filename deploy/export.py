"""A trained policy written for deployment: TorchScript, ONNX and ``policy.json`` (``play.py --export``).

``export(runner, run_dir)`` writes the deployable actor (observation normaliser + MLP,
deterministic) as ``policy.pt`` and ``policy.onnx`` with a dynamic batch axis, and the layout file
``policy.json`` (``deploy.spec``) that the rest of ``deploy/`` reads, with the robot's MJCF and
the assets it reads copied into ``robot/`` beside them (``deploy.bundle``: the folder deploys
without the repository); it returns the max abs difference of both files' actions against the
in-memory policy on random inputs.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from deploy.bundle import bundle_robot
from deploy.commands import CommandRange
from deploy.spec import DeployError, layout_from_env, write_spec


def export_onnx(actor: Any, path: Path) -> None:
    """The deployable actor as one ONNX file with a dynamic batch axis (``obs (B, D) -> actions (B, A)``)."""
    import onnx
    import torch

    model = actor.as_onnx(verbose=False).to("cpu").eval()
    (x,) = model.get_dummy_inputs()
    torch.onnx.export(
        model,
        (x.expand(2, -1).clone(),),  # a batch of 2: torch.export specialises a dimension traced at 1
        str(path),
        input_names=model.input_names,
        output_names=model.output_names,
        dynamic_shapes=({0: torch.export.Dim("batch")},),
        opset_version=18,
        external_data=False,
        verbose=False,
    )
    dim = onnx.load(str(path), load_external_data=False).graph.input[0].type.tensor_type.shape.dim[0]
    if not dim.dim_param:  # an op of the actor specialised the batch under torch.export
        raise DeployError(f"{path.name}: the exported graph has a fixed batch of {dim.dim_value}, not a dynamic one")


def _onnx_actions(path: Path, x: Any) -> tuple[Any, str]:
    """The ONNX file's actions for ``x`` and what ran them: onnxruntime where installed, else ONNX's
    reference evaluator."""
    try:
        import onnxruntime as ort

        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        return sess.run(None, {"obs": x.numpy()})[0], "onnxruntime"
    except ImportError:
        import onnx
        from onnx.reference import ReferenceEvaluator

        return ReferenceEvaluator(onnx.load(str(path))).run(None, {"obs": x.numpy()})[0], "onnx.reference"


def export(runner: Any, run_dir: Path, out_dir: Path | None = None, training: dict | None = None) -> dict:
    """TorchScript + ONNX of the deployable actor and its ``policy.json``; returns max abs diffs on
    random inputs.

    The exported files take the concatenation of the deployable observation groups (for ROA only
    the proprio history, its leading group) and are compared against the in-memory policy in eval
    mode on the same 64 random observations. ``policy.json`` holds the observation layout, the
    control and the actuator table of ``runner.env``; ``training`` (task, run, checkpoint) goes
    into it too, with the command ranges the checkpoint's curriculum had reached
    (``command_ranges``, where its ``env_state`` holds them), and its ``robot.mjcf`` names the copy
    of the robot under ``out_dir/robot/``. It
    is left out for an input that no deployment builds (``policy_json`` in the result says why).
    Files go into ``out_dir`` (default ``run_dir``).
    """
    import torch
    from tensordict import TensorDict

    out_dir = Path(out_dir or run_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    runner.export_policy_to_jit(str(out_dir), "policy.pt")
    actor = runner.alg.get_policy().to("cpu").eval()
    export_onnx(actor, out_dir / "policy.onnx")
    obs = runner.env.get_observations().to("cpu")
    x = torch.randn(64, actor.obs_dim) * 2.0
    groups, start = {}, 0
    for g in actor.obs_groups:
        d = obs[g].shape[-1]
        groups[g] = x[:, start : start + d]
        start += d
    deploy_dim = getattr(actor.as_jit(), "input_size", actor.obs_dim)  # ROA: the proprio history only
    x_in = x[:, :deploy_dim]
    with torch.no_grad():
        ref = actor(TensorDict(groups, batch_size=[64]))
        jit = torch.jit.load(str(out_dir / "policy.pt"))(x_in)
    out = {"torchscript_max_abs_diff": float((jit - ref).abs().max()), "input_dim": int(x_in.shape[1])}
    onnx_out, out["onnx_checked_with"] = _onnx_actions(out_dir / "policy.onnx", x_in)
    out["onnx_max_abs_diff"] = float(abs(torch.as_tensor(onnx_out) - ref).max())
    runner.alg.get_policy().to(runner.device)
    reached = CommandRange.from_env_state(getattr(runner, "loaded_env_state", None))
    if reached is not None:  # the command ranges this checkpoint trained on (sim2sim warns beyond them)
        training = {**(training or {}), "command_ranges": dataclasses.asdict(reached)}
    try:
        layout = layout_from_env(runner.env, list(actor.obs_groups), deploy_dim, training)
    except ValueError as e:  # an input no deployment builds (the oracle's full state): no layout file
        out["policy_json"] = f"not written: {e}"
        (out_dir / "policy.json").unlink(missing_ok=True)  # an older export's layout must not stay beside this policy
    else:
        layout["robot"]["mjcf"] = bundle_robot(runner.env.cfg.robot.mjcf_path, out_dir)  # relative to out_dir
        write_spec(out_dir / "policy.json", layout)
        out["policy_json"] = "written"
    return out
