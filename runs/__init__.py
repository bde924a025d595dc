"""The library under the command-line scripts: make, train, load and roll out runs of registered tasks.

``train.py``, ``play.py``, ``evaluate.py`` and ``bench.py`` parse their flags and call these modules;
everything here takes explicit arguments and raises ``RunError`` for bad input (a script prints it
as one ``error:`` line and exits 2).

- ``runs.make``         the env and the runner of a task (the classes ``cfg.TASKS`` names), device choice
- ``runs.training``     ``TrainOptions`` -> resolved configs, run folder, env and runner (``build``), ``learn``
- ``runs.teacher``      a student run's teacher: its run checked, its servos (``ControlCfg``), its spec
- ``runs.loading``      a trained run rebuilt for a rollout from its ``config.json`` (``load_run``), ``place``
- ``runs.rollout``      tracking error and falls of a rollout, frames of env 0 for a video
- ``runs.evaluation``   the paper's comparison rollout: placement over terrain types, metrics, held commands
- ``runs.report``       TensorBoard curves, aggregation over seeds, ``table.md`` and the plots, ``results.json``
- ``runs.diagnostics``  shared arguments and loading of the rollout diagnostics in ``docs/scripts/``
- ``runs.benchmark``    throughput of physics, env step and iterations (``bench.py``)

Policy export (TorchScript, ONNX, ``policy.json``) is ``deploy.export``.
"""

from __future__ import annotations

from pathlib import Path

LOG_ROOT = Path(__file__).resolve().parents[1] / "logs"
"""Where runs go unless a ``--log_root`` says otherwise: ``logs/<task>/<run>/`` of the checkout."""


class RunError(Exception):
    """Bad input to a run (a flag, a run folder, a config item): one line for the user."""
