"""A run's config.json read back into its config (``cfg.records``): the round trip, the reading
rules, and ``--resume`` / ``play.py`` building the env a run recorded, not the code's defaults."""

from __future__ import annotations

import copy
import dataclasses
import json
import warnings
from pathlib import Path

import pytest

import play
import train
from cfg import TASKS, get_task, paper_teacher_env_cfg, teacher_env_cfg
from cfg.overrides import apply_overrides, jsonable
from cfg.records import RecordError, RecordWarning, env_from_record, from_record, read_record
from runs.loading import LoadedRun, load_run
from runs.training import build

ARGS = ["--device", "cpu", "--num_envs", "4", "--terrain_levels", "2", "--max_iterations", "1"]
PACK = Path(__file__).resolve().parents[1] / "resources" / "teachers" / "casbot_teacher"
STUDENT_PACK = PACK.parents[1] / "students" / "casbot_student"


def record_of(cfg) -> dict:
    """``cfg`` as a run's config.json records it (through JSON text: lists, dotted names, Infinity)."""
    return json.loads(json.dumps(jsonable(dataclasses.asdict(cfg))))


@pytest.mark.parametrize("task", sorted(TASKS))
def test_every_task_default_env_round_trips(task):
    cfg = get_task(task).env_cfg()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert env_from_record(record_of(cfg), get_task(task).env_cfg()) == cfg
        assert env_from_record(record_of(cfg)) == cfg  # complete records need no task default


def test_a_config_with_set_items_round_trips_with_its_types():
    cfg = teacher_env_cfg()
    apply_overrides(
        {"env": cfg},
        [
            "env.rewards.contact_forces.weight=-0.01",
            "env.rewards.contact_forces.params.threshold=600",
            'env.rewards.default_joint_pos.params.joints=["hip_yaw", "hip_roll"]',
            "env.randomization.friction=[0.3, 1.0]",
            "env.observations.command_scale=[1.0, 1.0, 0.5]",
            "env.terrain.proportions.rough=7",
            "env.commands.heading_command=true",
            "env.rewards.only_positive=false",
        ],
    )
    back = env_from_record(record_of(cfg))
    assert back == cfg
    assert back.randomization.friction == (0.3, 1.0) and back.observations.command_scale == (1.0, 1.0, 0.5)
    assert back.rewards.contact_pattern.params["w"] == float("inf")  # JSON Infinity
    assert back.rewards.tracking_lin_vel.func is cfg.rewards.tracking_lin_vel.func  # dotted name imported again
    assert back.rewards.default_joint_pos.params["joints"] == ["hip_yaw", "hip_roll"]


def test_a_recorded_value_wins_over_the_default_and_ints_widen_to_floats():
    rec = record_of(teacher_env_cfg())
    rec["rewards"]["contact_forces"]["weight"] = -0.2
    rec["rewards"]["contact_forces"]["params"]["threshold"] = 650  # an int where a float is
    rec["episode_length_s"] = 10
    cfg = env_from_record(rec)
    assert cfg.rewards.contact_forces.weight == -0.2
    assert cfg.rewards.contact_forces.params["threshold"] == 650.0 and isinstance(cfg.episode_length_s, float)


def test_keys_the_code_lacks_are_one_error_naming_each():
    rec = record_of(teacher_env_cfg())
    rec["rewards"]["old_term"] = {"func": "envs.mdp.rewards.collision", "weight": 1.0, "params": {}}
    rec["control"]["gain"] = 3.0
    rec["rewards"]["collision"]["params"]["radius"] = 0.2
    with pytest.raises(RecordError, match="run/config.json: ") as got:
        env_from_record(rec, source="run/config.json")
    msg = str(got.value)
    assert "env.rewards.old_term" in msg and "env.control.gain" in msg and "env.rewards.collision.params.radius" in msg
    assert "\n" not in msg


def test_fields_the_record_lacks_take_the_defaults_with_one_warning():
    rec = record_of(teacher_env_cfg())
    del rec["randomization"]["lag_step_s"]
    del rec["rewards"]["termination"]  # a whole reward term
    del rec["rewards"]["tracking_ang_vel"]["params"]["filter_s"]  # a term parameter
    rec["commands"]["init_yaw"] = 0.3  # a recorded value next to the missing ones stays
    with pytest.warns(RecordWarning) as got:
        cfg = env_from_record(rec, source="run/config.json")
    assert len(got) == 1
    msg = str(got[0].message)
    for key in (
        "env.randomization.lag_step_s",
        "env.rewards.termination",
        "env.rewards.tracking_ang_vel.params.filter_s",
    ):
        assert key in msg
    assert msg.startswith("run/config.json")
    default = paper_teacher_env_cfg()  # what env_from_record fills in without a task's default
    assert cfg.randomization.lag_step_s == default.randomization.lag_step_s
    assert cfg.rewards.termination == default.rewards.termination
    assert cfg.rewards.tracking_ang_vel.params["filter_s"] == default.rewards.tracking_ang_vel.params["filter_s"]
    assert cfg.commands.init_yaw == 0.3
    # the task's default fills in (the student's observation groups, not EnvCfg's)
    student = get_task("casbot_student").env_cfg()
    rec = record_of(student)
    del rec["observations"]["groups"]
    with pytest.warns(RecordWarning, match="env.observations.groups"):
        assert (
            env_from_record(rec, get_task("casbot_student").env_cfg()).observations.groups
            == student.observations.groups
        )


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda r: r["rewards"].__setitem__("only_positive", 1), r"env.rewards.only_positive: expected a bool, got 1"),
        (lambda r: r["terrain"].__setitem__("num_levels", 2.5), r"env.terrain.num_levels: expected an int"),
        (lambda r: r["randomization"].__setitem__("friction", [0.2]), r"env.randomization.friction: expected 2 values"),
        (lambda r: r["rewards"]["collision"].__setitem__("func", "envs.mdp.rewards.nope"), "no function"),
        (lambda r: r.__setitem__("control", 0.25), r"env.control: expected a section"),
        (lambda r: r["rewards"]["collision"].__setitem__("weight", "heavy"), r"env.rewards.collision.weight"),
    ],
)
def test_values_of_the_wrong_type_name_the_key(edit, message):
    rec = record_of(teacher_env_cfg())
    edit(rec)
    with pytest.raises(RecordError, match=message):
        env_from_record(rec)


def test_from_record_does_not_touch_the_default_or_the_record():
    default = teacher_env_cfg()
    rec = record_of(default)
    rec["rewards"]["collision"]["params"]["threshold"] = 0.3
    before = copy.deepcopy(rec)
    cfg = from_record(rec, default)
    cfg.rewards.collision.params["threshold"] = 0.9
    assert rec == before and default.rewards.collision.params["threshold"] == 0.1


def test_a_recorded_single_rough_noise_reads_as_the_amplitude_of_every_level():
    """``terrain.rough_noise`` was one amplitude for every level; such a record reads as the pair
    (level 0, top) of that amplitude, today's pair passes through, and the record is not changed."""
    rec = record_of(paper_teacher_env_cfg())
    rec["terrain"]["rough_noise"] = 0.03
    before = copy.deepcopy(rec)
    assert env_from_record(rec, paper_teacher_env_cfg()).terrain.rough_noise == (0.03, 0.03)
    assert rec == before
    rec["terrain"]["rough_noise"] = [0.0, 0.04]
    assert env_from_record(rec, paper_teacher_env_cfg()).terrain.rough_noise == (0.0, 0.04)
    rec["terrain"]["rough_noise"] = "loud"
    with pytest.raises(RecordError, match="env.terrain.rough_noise: expected a list"):
        env_from_record(rec, paper_teacher_env_cfg())


def test_a_retired_field_reads_only_at_its_off_value():
    """``commands.turning_share`` left the code: a record holding it at 0 (trained without it; the
    shipped packs' records do) reads as without it, with no warning; at any other value the record
    is refused, naming the field, because the code cannot rebuild that env."""
    rec = record_of(teacher_env_cfg())
    rec["commands"]["turning_share"] = 0.0
    before = copy.deepcopy(rec)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordWarning)
        assert env_from_record(rec, teacher_env_cfg()) == teacher_env_cfg()
    assert rec == before
    rec["commands"]["turning_share"] = 0.1
    with pytest.raises(RecordError, match=r"run.json: env.commands.turning_share = 0.1: removed from the code"):
        env_from_record(rec, teacher_env_cfg(), source="run.json")


def test_the_shipped_packs_record_every_field_and_train_py_defaults():
    """The shipped teacher's and student's config.json are complete for this code's EnvCfg (a field
    added to EnvCfg needs its value in those records: the one the policy trained with), and both
    were trained under the paper's reward table: their env sections equal ``casbot_teacher_paper``'s
    env (the seed, the number of envs and the student's observation groups aside)."""
    for pack in (PACK, STUDENT_PACK):
        record = read_record(pack)
        task = get_task(record["task"])
        with warnings.catch_warnings():
            warnings.simplefilter("error", RecordWarning)
            cfg = env_from_record(record["env"], task.env_cfg())
        default = get_task("casbot_teacher_paper").env_cfg()
        default.num_envs, default.seed = cfg.num_envs, cfg.seed
        default.observations.groups = task.env_cfg().observations.groups
        assert cfg == default, pack
        assert cfg.control.actuator == "derived" and cfg.randomization.restitution_keeps_stiffness is True
        # its recorded --set items are already in its env section
        again = copy.deepcopy(cfg)
        apply_overrides({"env": again}, [o for o in record["overrides"] if o.startswith("env.")])
        assert again == cfg


def test_read_record_errors_name_the_file(tmp_path):
    with pytest.raises(RecordError, match="cannot be read"):
        read_record(tmp_path)
    (tmp_path / "config.json").write_text("{not json")
    with pytest.raises(RecordError, match="not valid JSON"):
        read_record(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"task": "casbot_teacher"}))
    with pytest.raises(RecordError, match="no env section"):
        read_record(tmp_path)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A one-iteration teacher run: ``(log_root, run_dir)``."""
    root = tmp_path_factory.mktemp("logs")
    assert train.main(["--task", "casbot_teacher", "--run_name", "r", "--log_root", str(root)] + ARGS) == 0
    return root, root / "casbot_teacher" / "r"


def _load(run_dir: Path, root: Path, **kw) -> LoadedRun:
    """``play.py``'s rollout of ``run_dir``: 2 robots on the CPU, seed 0."""
    return load_run("casbot_teacher", run_dir, log_root=root, device="cpu", num_envs=2, seed=0, **kw)


def test_play_and_resume_build_the_recorded_env_not_the_defaults(run, tmp_path):
    """A value written into config.json (no --set item behind it) is what play.py and --resume
    build; a rollout's and a resume's own --set items go on top."""
    import shutil

    root, src = run
    run_dir = tmp_path / "casbot_teacher" / "r"
    shutil.copytree(src, run_dir)
    cfg = json.loads((run_dir / "config.json").read_text())
    assert cfg["overrides"] == []
    cfg["env"]["rewards"]["contact_forces"]["weight"] = -0.123
    cfg["env"]["randomization"]["lag_step_s"] = 0.005
    (run_dir / "config.json").write_text(json.dumps(cfg, indent=2))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordWarning)
        env, _, _, _ = _load(run_dir, tmp_path)
    assert env.cfg.rewards.contact_forces.weight == -0.123 and env.cfg.randomization.lag_step_s == 0.005
    env, _, _, _ = _load(run_dir, tmp_path, sets=["env.randomization.lag_step_s=0.001"])
    assert env.cfg.randomization.lag_step_s == 0.001 and env.cfg.rewards.contact_forces.weight == -0.123
    resume = ["--task", "casbot_teacher", "--resume", "--load_run", "r", "--log_root", str(tmp_path), "--device", "cpu"]
    runner, _, _ = build(train.parse_args(resume))
    assert runner.env.cfg.rewards.contact_forces.weight == -0.123 and runner.env.num_envs == 4
    assert json.loads((run_dir / "config.json").read_text()) == cfg  # nothing changed: not rewritten
    runner, _, _ = build(train.parse_args(resume + ["--set", "env.rewards.collision.weight=-0.7"]))
    assert runner.env.cfg.rewards.collision.weight == -0.7 and runner.env.cfg.rewards.contact_forces.weight == -0.123
    rec = json.loads((run_dir / "config.json").read_text())
    assert rec["overrides"] == ["env.rewards.collision.weight=-0.7"]
    assert rec["env"]["rewards"]["collision"]["weight"] == -0.7 and rec["env"]["randomization"]["lag_step_s"] == 0.005


def test_a_resume_completes_a_record_that_lacks_fields(run, tmp_path):
    import shutil

    _, src = run
    run_dir = tmp_path / "casbot_teacher" / "r"
    shutil.copytree(src, run_dir)
    cfg = json.loads((run_dir / "config.json").read_text())
    del cfg["env"]["commands"]["heading_command"]
    (run_dir / "config.json").write_text(json.dumps(cfg, indent=2))
    resume = ["--task", "casbot_teacher", "--resume", "--load_run", "r", "--log_root", str(tmp_path), "--device", "cpu"]
    with pytest.warns(RecordWarning, match="env.commands.heading_command"):
        build(train.parse_args(resume))
    # the record now says what the resumed run trains with
    assert json.loads((run_dir / "config.json").read_text())["env"]["commands"]["heading_command"] is False


def test_a_record_the_code_cannot_read_exits_2_with_one_line(run, tmp_path, capsys):
    import shutil

    _, src = run
    run_dir = tmp_path / "casbot_teacher" / "r"
    shutil.copytree(src, run_dir)
    cfg = json.loads((run_dir / "config.json").read_text())
    cfg["env"]["control"]["gain"] = 3.0
    (run_dir / "config.json").write_text(json.dumps(cfg, indent=2))
    resume = ["--task", "casbot_teacher", "--resume", "--load_run", "r", "--log_root", str(tmp_path), "--device", "cpu"]
    for main, argv in (
        (train.main, resume + ["--max_iterations", "1"]),
        (play.main, ["--task", "casbot_teacher", "--load_run", str(run_dir), "--device", "cpu", "--steps", "1"]),
    ):
        rc, err = main(argv), capsys.readouterr().err
        assert rc == 2 and "env.control.gain" in err and len(err.strip().splitlines()) == 1, err
    other = ["--task", "casbot_student", "--teacher", str(run_dir), "--resume", "--load_run", str(run_dir)]
    assert train.main(other + ["--log_root", str(tmp_path), "--device", "cpu"]) == 2
    assert "trained as 'casbot_teacher', not 'casbot_student'" in capsys.readouterr().err
