"""``policy.onnx`` through onnxruntime, checked against its ``policy.json`` before it runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deploy.spec import DeployError, PolicySpec, load_spec


def find_policy(path: str | Path) -> tuple[Path, Path]:
    """``(policy.json, policy.onnx)`` of an export folder (a run folder after ``play.py --export``),
    or of a ``policy.onnx`` / ``policy.json`` path; ``DeployError`` when one is missing."""
    p = Path(path)
    if p.is_dir():
        layout = p / "policy.json"
    elif p.suffix == ".onnx":
        layout = p.with_suffix(".json")
    else:
        layout = p
    if not p.exists():
        raise DeployError(f"{p} does not exist")
    if not layout.is_file():
        raise DeployError(
            f"no {layout.name} in {layout.parent}: export the run first (python play.py --load_run RUN --export)"
        )
    return layout, p if p.suffix == ".onnx" else layout.parent


class OnnxPolicy:
    """The exported actor: ``obs (input_size,)`` or ``(B, input_size)`` float32 -> actions ``(num_actions,)``
    or ``(B, num_actions)``. Construction checks the graph's input and output sizes against the layout."""

    def __init__(self, onnx_path: str | Path, spec: PolicySpec):
        try:
            import onnxruntime as ort
        except ImportError as e:
            raise DeployError("onnxruntime is not installed (pip install onnxruntime, or the export extra)") from e
        onnx_path = Path(onnx_path)
        if not onnx_path.is_file():
            raise DeployError(f"{onnx_path} not found (policy.json names {spec.onnx_file!r})")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1  # one robot: a thread pool costs more than it saves
        try:
            self.session = ort.InferenceSession(str(onnx_path), opts, providers=["CPUExecutionProvider"])
        except Exception as e:  # onnxruntime raises its own exception types for unreadable graphs
            raise DeployError(f"{onnx_path} cannot be loaded by onnxruntime: {e}") from e
        ins, outs = self.session.get_inputs(), self.session.get_outputs()
        if len(ins) != 1 or len(outs) != 1:
            raise DeployError(f"{onnx_path.name} has {len(ins)} inputs and {len(outs)} outputs; expected one of each")
        self.input_name, self.output_name = ins[0].name, outs[0].name
        size, acts = ins[0].shape[-1], outs[0].shape[-1]
        if size != spec.input_size:
            raise DeployError(
                f"{onnx_path.name} takes {size} inputs but {spec.path.name} lays out {spec.input_size} "
                f"({spec.describe_inputs()}): the policy and its layout file are from different exports"
            )
        if isinstance(acts, int) and acts != spec.num_actions:
            raise DeployError(
                f"{onnx_path.name} gives {acts} actions but {spec.path.name} drives {spec.num_actions} joints"
            )
        self.input_size, self.num_actions = size, spec.num_actions

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        out = self.session.run([self.output_name], {self.input_name: x[None] if single else x})[0]
        return out[0] if single else out


def load_policy(path: str | Path) -> tuple[PolicySpec, OnnxPolicy]:
    """The layout and the checked ONNX policy of an export folder or file (see :func:`find_policy`)."""
    layout, where = find_policy(path)
    spec = load_spec(layout)
    onnx_path = where if where.suffix == ".onnx" else where / spec.onnx_file
    return spec, OnnxPolicy(onnx_path, spec)
