"""Deployment path on the CPU: policy.json, the deploy-side observation builder, sim2sim in native MuJoCo."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

import play
from cfg import teacher_env_cfg
from deploy import sim2sim
from deploy.commands import CommandSchedule
from deploy.observations import PolicyInput, SimPrivilegedFrame
from deploy.policy import load_policy
from deploy.scene import SceneCfg, SimRobot, build_model
from deploy.spec import DeployError, layout_from_env, load_spec, write_spec
from tests.conftest import quiet, small

PACK = Path(__file__).resolve().parents[1] / "resources" / "teachers" / "casbot_teacher"
TOL = 1e-4
"""Float tolerance between the env (float32, MuJoCo-Warp) and the deploy side (float64, MuJoCo)."""


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The shipped teacher exported by ``play.py --export`` into a temporary folder (not the pack's),
    and the export's printed check of both files against the in-memory policy."""
    out = tmp_path_factory.mktemp("export")
    buf = io.StringIO()
    args = ["--load_run", str(PACK), "--export", "--export_dir", str(out), "--device", "cpu", "--num_envs", "1"]
    with contextlib.redirect_stdout(buf):
        rc = play.main(args + ["--set", "env.terrain.kind=flat"])  # the terrain plays no part in an export
    assert rc == 0
    diffs = json.loads(buf.getvalue().strip().splitlines()[-1])
    return out, diffs


def _slice_names(spec) -> list[str]:
    """``"group[frame k].component"`` for every entry of the policy input, in order."""
    names = []
    for g in spec.inputs:
        layout = spec.frames[g.frame]
        per_entry = [""] * layout.size
        for c in layout.components.values():
            per_entry[c.start : c.end] = [c.name] * c.size
        names += [f"{g.group}[frame {k}].{n}" for k in range(g.frames) for n in per_entry]
    return names


def _assert_same(deploy: np.ndarray, env: np.ndarray, names: list[str], when: str) -> None:
    diff = np.abs(deploy.astype(np.float64) - env.astype(np.float64))
    worst: dict[str, float] = {}
    for i in np.flatnonzero(diff > TOL):
        worst[names[i]] = max(worst.get(names[i], 0.0), float(diff[i]))
    assert not worst, f"{when}: deploy-side input differs from the env's in " + ", ".join(
        f"{k} (max |diff| {v:.3g})" for k, v in worst.items()
    )


def test_deploy_builder_matches_the_training_env(tmp_path):
    """One teacher world on flat ground, nominal robot: after the reset and at every one of 25 steps
    under random actions, the env's MuJoCo state is copied into the native model and the deploy
    side builds the whole input (15 proprio + 3 privileged frames) from its encoders, IMU and the
    simulator; it equals the env's observation entry by entry (a mismatch names its slice). The
    foot contacts are those of the env's last physics step, replayed from its snapshot before it.
    A student's layout (proprio history only) builds its input without the simulator. The env stops
    its gait clock for standing commands (``gait.still_command``): 25 steps walk, the last 5 stand
    (clock and stance mask at phase 0 on both sides)."""
    import mujoco

    from envs.locomotion_env import CasbotLocomotionEnv

    cfg = quiet(small(teacher_env_cfg(), num_envs=1, levels=1))
    cfg.terrain.kind = "flat"
    cfg.gait.still_command = 0.1
    env = CasbotLocomotionEnv(cfg, "cpu")
    spec = load_spec(write_spec(tmp_path / "policy.json", layout_from_env(env, ["policy", "privileged"], 1344)))
    assert spec.still_command == 0.1
    assert spec.input_size == env.get_observations()["policy"].shape[1] + env.get_observations()["privileged"].shape[1]
    robot = SimRobot(build_model(spec, SceneCfg()), spec)
    inputs = PolicyInput(spec, SimPrivilegedFrame(spec, robot))
    names = _slice_names(spec)
    with pytest.raises(DeployError, match="simulation-only"):  # a teacher needs the simulator's frame
        PolicyInput(spec)
    student = load_spec(write_spec(tmp_path / "student.json", layout_from_env(env, ["policy"], 705)))
    student_inputs = PolicyInput(student)  # proprioception only: encoders, IMU, command, clock

    def compare(obs, when: str, targets=None) -> None:
        d = robot.data
        if targets is not None:  # the env's last physics step again: the foot forces that acted in it
            d.qpos[:], d.qvel[:] = env.sim.snap_qpos[-2, 0].numpy(), env.sim.snap_qvel[-2, 0].numpy()
            robot.step(targets, substeps=1)
        d.qpos[:], d.qvel[:] = env.sim.qpos[0].numpy(), env.sim.qvel[0].numpy()
        mujoco.mj_forward(robot.model, d)  # the sensors at the env's state
        got = inputs.observe(robot.read_sensors(), env.commands[0].numpy())
        want = torch.cat([obs["policy"][0], obs["privileged"][0]]).numpy()
        _assert_same(got, want, names, when)
        got = student_inputs.observe(robot.read_sensors(), env.commands[0].numpy())
        _assert_same(got, obs["policy"][0].numpy(), names, f"{when} (student layout)")

    compare(env.get_observations(), "after the reset")
    env.commands[:] = torch.tensor([0.4, -0.2, 0.3])
    gen = torch.Generator().manual_seed(0)
    for k in range(30):
        if k == 25:  # stand: the clock stops at its start on both sides
            env.commands[:] = 0.0
        act = 0.8 * torch.randn(1, env.num_actions, generator=gen)
        obs, _, dones, _ = env.step(act)
        assert not dones.any()
        sent = act[0].clamp(-spec.clip_actions, spec.clip_actions).numpy()
        inputs.sent(sent)
        student_inputs.sent(sent)
        compare(obs, f"step {k + 1}", spec.default_joint_pos + spec.action_scale * sent)
    assert env.gait_clock[0].tolist() == [0.0, 1.0] and env.episode_length_buf.item() == 30


def test_export_onnx_runs_a_batch_of_64_in_onnxruntime(exported):
    """The ONNX graph has a dynamic batch axis: onnxruntime runs 64 rows at once, each as it runs alone,
    and the export's own check (64 random rows against the in-memory policy) passed with it."""
    ort = pytest.importorskip("onnxruntime")
    out, diffs = exported
    assert diffs["onnx_checked_with"] == "onnxruntime"
    assert diffs["onnx_max_abs_diff"] < 1e-4 and diffs["torchscript_max_abs_diff"] < 1e-5
    assert {p.name for p in out.iterdir()} >= {"policy.pt", "policy.onnx", "policy.json"}
    sess = ort.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    x = np.random.default_rng(0).normal(size=(64, diffs["input_dim"])).astype(np.float32)
    batch = sess.run(None, {"obs": x})[0]
    assert batch.shape == (64, 12)
    np.testing.assert_allclose(sess.run(None, {"obs": x[5:6]})[0][0], batch[5], atol=1e-5)


def test_shipped_teacher_walks_in_native_mujoco(exported):
    """The exported shipped teacher, driven by the deploy loop in native MuJoCo on flat ground at a
    held 0.5 m/s for 10 s (its privileged frame from the simulator), stays up and walks forward.
    Measured on the CPU: +0.347 m/s, 0 falls (training env: +0.345 m/s); threshold 0.25 m/s."""
    out, _ = exported
    spec, policy = load_policy(out)
    robot = SimRobot(build_model(spec, SceneCfg()), spec)
    report = sim2sim.run_native(spec, policy, robot, CommandSchedule.held((0.5, 0.0, 0.0), 10.0))
    assert report["falls"] == 0
    assert report["forward_speed"] > 0.25, report
    assert report["steps"] == 450  # 10 s at 50 Hz, less the 1 s warm-up


def test_policy_json_gait_still_command_reads_0_when_absent_and_refuses_bad_values(exported, tmp_path):
    """``observations.gait.still_command``: the export writes it (0 for the shipped teacher), a file
    without it reads 0, a negative or non-numeric one is one
    ``DeployError`` naming it."""
    out, _ = exported
    d = json.loads((out / "policy.json").read_text())
    assert d["observations"]["gait"]["still_command"] == 0.0
    shutil.copy(out / "policy.onnx", tmp_path / "policy.onnx")
    for value, error in ((None, None), (-0.1, ">= 0"), ("0.1", "must be float")):
        gait = dict(d["observations"]["gait"])
        gait.pop("still_command")
        if value is not None:
            gait["still_command"] = value
        e = {**d, "observations": {**d["observations"], "gait": gait}}
        (tmp_path / "policy.json").write_text(json.dumps(e))
        if error is None:
            assert load_spec(tmp_path / "policy.json").still_command == 0.0
        else:
            with pytest.raises(DeployError, match="still_command") as e:
                load_spec(tmp_path / "policy.json")
            assert error in str(e.value)


def test_sim2sim_refuses_a_policy_that_does_not_match_its_layout(exported, tmp_path, capsys):
    """A policy.onnx taking 10 inputs beside a policy.json laying out 1344: one error line, exit code 2."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper, numpy_helper

    out, _ = exported
    shutil.copy(out / "policy.json", tmp_path / "policy.json")
    w = numpy_helper.from_array(np.zeros((10, 12), dtype=np.float32), "w")
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["obs", "w"], ["actions"])],
        "wrong_size",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", 10])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["batch", 12])],
        [w],
    )
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)]), tmp_path / "policy.onnx")
    capsys.readouterr()
    assert sim2sim.main([str(tmp_path), "--seconds", "1", "--no_compare"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: policy.onnx takes 10 inputs"), err
    assert "1344" in err[0]


def test_export_folder_deploys_without_the_repository(exported, tmp_path, monkeypatch, capsys):
    """The export copies the robot MJCF into its ``robot/`` folder and policy.json names it by a
    relative path: a copy of the folder elsewhere runs the deploy loop with the repository's robot
    out of reach."""
    import deploy.spec

    out, _ = exported
    assert json.loads((out / "policy.json").read_text())["robot"]["mjcf"] == "robot/casbot_se.xml"
    copy = tmp_path / "elsewhere" / "policy"
    shutil.copytree(out, copy)
    monkeypatch.setattr(deploy.spec, "REPO_ROOT", tmp_path / "no_repository")
    spec = load_spec(copy / "policy.json")
    assert spec.mjcf_path() == copy / "robot" / "casbot_se.xml"
    capsys.readouterr()
    assert sim2sim.main([str(copy), "--seconds", "1.5", "--no_compare"]) == 0
    assert f"policy: {copy}" in capsys.readouterr().out


def test_bundle_copies_includes_and_the_assets_they_name(tmp_path):
    """``deploy.bundle``: the MJCF, its includes and the mesh, hfield and texture files under the
    compiler's directories are copied with their relative places; a named file that is missing is
    one ``DeployError``."""
    from deploy.bundle import bundle_robot, mjcf_files

    src = tmp_path / "src"
    (src / "assets" / "meshes").mkdir(parents=True)
    (src / "robot").mkdir()
    (src / "assets" / "meshes" / "foot.stl").write_bytes(b"solid foot")
    (src / "assets" / "grid.png").write_bytes(b"png")
    (src / "robot" / "main.xml").write_text(
        '<mujoco><compiler meshdir="../assets/meshes" texturedir="../assets"/><include file="legs.xml"/>'
        '<asset><texture name="g" type="2d" file="grid.png"/></asset></mujoco>'
    )
    (src / "robot" / "legs.xml").write_text('<mujoco><asset><mesh name="foot" file="foot.stl"/></asset></mujoco>')
    files = mjcf_files(src / "robot" / "main.xml")
    names = [f.relative_to(src).as_posix() for f in files]
    assert names[:2] == ["robot/main.xml", "robot/legs.xml"]
    assert sorted(names[2:]) == ["assets/grid.png", "assets/meshes/foot.stl"]
    rel = bundle_robot(src / "robot" / "main.xml", tmp_path / "export")
    assert rel == "robot/robot/main.xml"
    copied = sorted(p.relative_to(tmp_path / "export").as_posix() for p in (tmp_path / "export").rglob("*.*"))
    assert copied == ["robot/assets/grid.png", "robot/assets/meshes/foot.stl", "robot/robot/legs.xml", rel]
    (src / "assets" / "grid.png").unlink()
    with pytest.raises(DeployError, match="grid.png, which does not exist"):
        mjcf_files(src / "robot" / "main.xml")


def test_sim2sim_warns_of_a_command_outside_the_trained_range(exported, capsys):
    """A held command beyond the recorded command limits (|vx| <= 1.5 m/s) prints one warning line
    naming the range; a command inside it prints none."""
    out, _ = exported
    assert sim2sim.main([str(out), "--command", "99", "0", "0", "--seconds", "0.5", "--no_compare"]) == 0
    warn = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("warning:")]
    assert len(warn) == 1 and "outside the range the policy was trained on" in warn[0] and "vx 99" in warn[0], warn
    assert sim2sim.main([str(out), "--command", "1.0", "0", "0.5", "--seconds", "0.5", "--no_compare"]) == 0
    assert "warning:" not in capsys.readouterr().err
    # a curriculum that widens the forward speed alone: backward, sideways and yaw keep their initial
    # ranges (0.5 m/s, 0.5 rad/s); the default recipe's "forward_first" goes on to every limit
    from deploy.commands import CommandRange

    def trained(axes: str) -> CommandRange | None:
        c = {"init_lin_vel": 0.5, "init_yaw": 0.5, "lin_vel_limit": 1.5, "yaw_limit": 1.0, "curriculum_axes": axes}
        return CommandRange.from_training_env({"commands": c})

    rng = trained("forward")
    assert rng == CommandRange(1.5, 0.5, 0.5, 0.5)
    assert rng.outside((1.2, 0.0, 0.0)) == [] and len(rng.outside((-1.0, 0.8, 0.7))) == 3
    assert trained("forward_first") == CommandRange(1.5, 1.5, 1.5, 1.0)
    # an export records what the checkpoint's curriculum had reached, and that comes first
    state = {"cmd_forward_range": torch.tensor(1.2), "cmd_lin_range": torch.tensor(0.6), "cmd_yaw_range": 0.7}
    assert CommandRange.from_env_state(state) == CommandRange(1.2, 0.6, 0.6, 0.7)
    assert CommandRange.from_env_state(None) is None and CommandRange.from_env_state({"cmd_lin_range": 1}) is None
    old = {"cmd_lin_range": torch.tensor(0.9), "cmd_yaw_range": torch.tensor(0.9)}  # the "all" rule's state
    assert CommandRange.from_env_state(old) == CommandRange(0.9, 0.9, 0.9, 0.9)
    env = {"commands": {"init_lin_vel": 0.5, "init_yaw": 0.5, "lin_vel_limit": 1.5, "yaw_limit": 1.0}}
    ranges = {"forward": 1.2, "backward": 0.6, "lateral": 0.6, "yaw": 0.7}
    assert CommandRange.from_training({"command_ranges": ranges, "env": env}) == CommandRange(1.2, 0.6, 0.6, 0.7)
    assert CommandRange.from_training({"env": env}) == CommandRange(1.5, 1.5, 1.5, 1.0)  # older files
    assert len(CommandRange.from_training({"command_ranges": ranges}).outside((1.0, 1.0, 0.0))) == 1


def test_sim2sim_reports_the_spread_over_start_headings(exported, capsys):
    """``--headings K``: the native run from K evenly spaced start yaws, each starting facing its
    yaw, with the spread (max - min) of the forward speed over them."""
    from deploy.observations import euler_xyz

    out, _ = exported
    spec, policy = load_policy(out)
    robot = SimRobot(build_model(spec, SceneCfg()), spec)
    robot.reset(yaw=2.0)
    assert euler_xyz(robot.base_quat())[2] == pytest.approx(2.0)
    h = sim2sim.run_headings(spec, policy, robot, CommandSchedule.held((0.5, 0.0, 0.0), 1.5), 3, warmup_s=0.5)
    assert [r["yaw"] for r in h["headings"]] == pytest.approx([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
    speeds = [r["forward_speed"] for r in h["headings"]]
    assert h["forward_speed"]["spread"] == pytest.approx(max(speeds) - min(speeds))
    assert sim2sim.main([str(out), "--seconds", "1", "--headings", "2", "--no_compare"]) == 0
    text = capsys.readouterr().out
    assert "start headings" in text and "spread" in text
    assert sim2sim.main([str(out), "--headings", "0", "--no_compare"]) == 2
