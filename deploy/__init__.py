"""Deployment side of a trained policy: its layout file, observation builder and a sim2sim check.

- ``deploy.export``        ``policy.pt``, ``policy.onnx`` and ``policy.json`` of a trained runner (``play.py --export``)
- ``deploy.spec``          ``policy.json``: observation layout, control, actuator table (read and written)
- ``deploy.observations``  the policy input built from joint encoders and the IMU (students), plus the
                           simulation-only privileged frame of a teacher
- ``deploy.policy``        ``policy.onnx`` through onnxruntime, checked against the layout
- ``deploy.scene``         the robot in native MuJoCo (flat plane or a heightfield course), gains from the layout
- ``deploy.commands``      command schedules (held or scripted) and pushes
- ``deploy.report``        the per-run report, the same for both simulators
- ``deploy.train_env``     the same rollout in the training env (MuJoCo-Warp), for the sim2sim gap
- ``deploy.sim2sim``       ``python -m deploy.sim2sim DIR``: the exported policy walking in native MuJoCo,
                           with the same rollout in the training env beside it
- ``deploy.render``        headless GL selection and video writing (shared with ``play.py``)

Nothing here imports the training env's observation code: the builder follows ``policy.json`` only.
"""
