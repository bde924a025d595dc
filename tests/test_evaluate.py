"""Evaluation suite: metric functions against hand computation, placement, files, determinism."""

from __future__ import annotations

import json
import math

import pytest
import torch

import evaluate
import train
from envs.mdp.metrics import RolloutMetrics, cost_of_transport, mechanical_power, tracking_error
from envs.terrain import EVAL_GROUPS, SPLIT_GROUPS
from runs import RunError
from runs.evaluation import eval_env_overrides, eval_placement, evaluate_rollout, expand_seeds
from runs.report import final_level, format_mean_std, format_pct, mean_std, relative_change, terrain_level_curve
from tests.conftest import load_script

ARGS = ["--device", "cpu", "--num_envs", "4", "--terrain_levels", "2", "--max_iterations", "1"]


def test_tracking_error_and_power_by_hand():
    cmd = torch.tensor([[1.0, 0.0], [0.0, -1.5]])
    v = torch.tensor([[0.7, 0.4], [0.0, -1.5]])
    assert torch.allclose(tracking_error(cmd, v), torch.tensor([0.5, 0.0]))
    tau = torch.tensor([[10.0, -2.0], [0.0, 3.0]])
    qd = torch.tensor([[1.0, 2.0], [5.0, -1.0]])
    assert torch.allclose(mechanical_power(tau, qd), torch.tensor([14.0, 3.0]))


def test_cost_of_transport_of_a_constructed_trajectory():
    # robot 0: 2 kg at 1 m/s for 10 steps of 0.1 s with 19.62 W -> E = 19.62 J over d = 1 m -> CoT = 1
    # robot 1: 4 kg at 0.5 m/s, 49.05 W, one step (of 11) excluded as a fall step -> CoT = 49.05 / (4 g 0.5) = 2.5
    acc = RolloutMetrics(2, "cpu")
    dt = 0.1
    for t in range(11):
        valid = torch.tensor([t < 10, t != 3])
        fell = torch.tensor([False, t == 3])
        v = torch.tensor([[1.0, 0.0], [0.0, 0.5]])
        cmd = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
        tau = torch.tensor([[19.62, 0.0], [49.05, 0.0]])
        qd = torch.tensor([[1.0, 0.0], [1.0, 0.0]])
        acc.add(cmd, v, tau, qd, torch.tensor([2.0, 4.0]), dt, valid, fell)
    res = acc.reduce(torch.tensor([0, 1]), ["a", "b"])
    assert res["a"]["cot"] == pytest.approx(1.0)
    assert res["b"]["cot"] == pytest.approx(2.5)
    assert res["a"]["tracking_error"] == pytest.approx(0.0)
    assert res["b"]["tracking_error"] == pytest.approx(0.5)
    assert res["b"]["falls_per_robot"] == 1.0 and res["b"]["steps"] == 10
    e = torch.tensor([19.62, 1.0])
    assert torch.isnan(cost_of_transport(e, torch.tensor([2.0, 2.0]), torch.tensor([1.0, 0.0])))[1]


def test_falls_by_cause_count_only_steps_that_fell():
    # 3 robots in 2 groups; causes (low_base, tilt) given on every step, counted only where the step fell
    acc = RolloutMetrics(3, "cpu", ("low_base", "tilt"))
    z, v = torch.zeros(3, 2), torch.ones(3, 2)
    steps = [  # (fell, causes)
        ([True, False, False], [[True, True], [True, False], [False, False]]),
        ([False, True, True], [[True, False], [False, True], [True, False]]),
        ([True, False, True], [[False, True], [False, False], [True, True]]),
    ]
    for k, (fell, causes) in enumerate(steps):
        f = torch.tensor(fell)
        fault = torch.tensor([False, k == 0, False])  # robot 1 diverges once: a reset, not a fall
        tau = torch.zeros(3, 1)
        acc.add(z, v, tau, tau, torch.ones(3), 0.02, ~(f | fault), f, torch.tensor(causes), fault)
    res = acc.reduce(torch.tensor([0, 1, 1]), ["a", "b"])
    assert res["a"]["faults_per_robot"] == 0.0 and res["b"]["faults_per_robot"] == 0.5
    assert res["a"]["falls_per_robot"] == 2.0 and res["a"]["falls_by_cause"] == {"low_base": 1.0, "tilt": 2.0}
    assert res["b"]["falls_per_robot"] == 1.5 and res["b"]["falls_by_cause"] == {"low_base": 1.0, "tilt": 1.0}
    assert "falls_by_cause" not in RolloutMetrics(3, "cpu").reduce(torch.zeros(3, dtype=torch.long), ["a"])["a"]


@pytest.mark.parametrize("split", [False, True])
def test_placement_spreads_robots_over_the_four_types(teacher_env, split):
    """The paper's 4 types, or (``--split_types``) 6 with the up and down halves apart."""
    env = teacher_env
    groups = SPLIT_GROUPS if split else EVAL_GROUPS
    levels, cols, group, names = eval_placement(env, [0, 1], SPLIT_GROUPS if split else None)
    assert names == list(groups) and len(names) == (6 if split else 4)
    counts = torch.bincount(group, minlength=len(names))
    assert counts.max() - counts.min() <= 1
    types = env.tterrain.types[cols]
    for g, name in enumerate(names):
        allowed = torch.tensor([int(t) for t in groups[name]])
        assert torch.isin(types[group == g], allowed).all()
    assert set(levels.tolist()) <= {0, 1}
    if split:  # each paper type is the union of its halves
        for name, members in EVAL_GROUPS.items():
            assert set(members) == {t for k, ts in SPLIT_GROUPS.items() if k.startswith(name.split("_")[0]) for t in ts}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("evlogs")
    for task in ("casbot_baseline", "casbot_roa"):
        assert train.main(["--task", task, "--run_name", "r", "--log_root", str(root)] + ARGS) == 0
    return root


def test_evaluate_writes_table_plots_and_is_deterministic(runs, tmp_path, capsys):
    specs = ["--run", f"tmp={runs / 'casbot_baseline' / 'r'}", "--run", f"{runs / 'casbot_roa' / 'r'}"]
    common = ["--num_envs", "8", "--steps", "6", "--device", "cpu", "--seed", "3", "--log_root", str(runs)]
    assert evaluate.main(specs + common + ["--out", str(tmp_path / "a")]) == 0
    assert evaluate.main(specs + common + ["--out", str(tmp_path / "b")]) == 0
    for f in ("results.json", "table.md", "terrain_level.png", "tracking_error.png", "cot.png"):
        assert (tmp_path / "a" / f).stat().st_size > 0, f
    a = json.loads((tmp_path / "a" / "results.json").read_text())["aggregate"]
    b = json.loads((tmp_path / "b" / "results.json").read_text())["aggregate"]
    assert a == b  # same checkpoints + seed -> same numbers
    assert set(a) == {"tmp", "roa"}
    for g in EVAL_GROUPS:
        assert a["tmp"][g]["tracking_error"][0] > 0 and a["roa"][g]["cot"][0] > 0
    table = (tmp_path / "a" / "table.md").read_text()
    assert "TMP vs ROA (%)" in table and "stairs" in table
    falls = [line for line in table.splitlines() if line.startswith("| falls per robot | stairs |")]
    tmp_f, roa_f = a["tmp"]["stairs"]["falls_per_robot"], a["roa"]["stairs"]["falls_per_robot"]
    pct = format_pct(relative_change(tmp_f[0], roa_f[0]))
    assert falls == [f"| falls per robot | stairs | {format_mean_std(tmp_f)} | {format_mean_std(roa_f)} | {pct} |"]
    assert a["tmp"]["final_level"][0] == pytest.approx(
        final_level(terrain_level_curve(runs / "casbot_baseline" / "r")[1])
    )


def test_from_results_redraws_and_merges_without_rollouts(runs, tmp_path, capsys):
    """``--from_results``: table.md from a results.json equals the one its rollout wrote; several
    files merge by method (aggregate over the merged runs); mixed settings and bad files are refused."""
    run = lambda m, t: ["--run", f"{m}={runs / t / 'r'}"]  # noqa: E731
    common = ["--num_envs", "4", "--steps", "3", "--device", "cpu", "--log_root", str(runs)]
    assert evaluate.main(run("tmp", "casbot_baseline") + common + ["--out", str(tmp_path / "a")]) == 0
    assert (
        evaluate.main(run("tmp", "casbot_roa") + run("roa", "casbot_roa") + common + ["--out", str(tmp_path / "b")])
        == 0
    )
    fa, fb = tmp_path / "a" / "results.json", tmp_path / "b" / "results.json"
    table_a, json_a = (tmp_path / "a" / "table.md").read_text(), fa.read_text()
    (tmp_path / "a" / "table.md").unlink()
    assert evaluate.main(["--from_results", str(fa)]) == 0  # in place: table redrawn, results.json kept
    assert (tmp_path / "a" / "table.md").read_text() == table_a and fa.read_text() == json_a
    assert (tmp_path / "a" / "cot.png").stat().st_size > 0
    assert evaluate.main(["--from_results", str(fa), "--from_results", str(fb), "--out", str(tmp_path / "m")]) == 0
    merged = json.loads((tmp_path / "m" / "results.json").read_text())
    ra, rb = json.loads(json_a)["runs"], json.loads(fb.read_text())["runs"]
    assert [r["run"] for r in merged["runs"]["tmp"]] == [ra["tmp"][0]["run"], rb["tmp"][0]["run"]]
    errs = [ra["tmp"][0]["terrain"]["stairs"]["tracking_error"], rb["tmp"][0]["terrain"]["stairs"]["tracking_error"]]
    assert merged["aggregate"]["tmp"]["stairs"]["tracking_error"] == pytest.approx(list(mean_std(errs)))
    assert merged["aggregate"]["tmp"]["runs"] == 2 and merged["aggregate"]["roa"]["runs"] == 1
    assert "TMP vs ROA (%)" in (tmp_path / "m" / "table.md").read_text()
    capsys.readouterr()
    assert (
        evaluate.main(
            common[:2] + ["--steps", "2", "--device", "cpu"] + run("roa", "casbot_roa") + ["--out", str(tmp_path / "c")]
        )
        == 0
    )
    bad = [
        (["--from_results", str(fa), "--from_results", str(tmp_path / "c" / "results.json")], "different settings"),
        (["--from_results", str(fa), "--from_results", str(fb), "--out", str(tmp_path / "a")], "overwrite the input"),
        (["--from_results", str(tmp_path / "none.json")], "no such file"),
        (["--from_results", str(tmp_path / "a" / "table.md")], "not an evaluate.py results.json"),
        (["--from_results", str(fa)] + run("tmp", "casbot_roa"), "either --run"),
        ([], "either --run"),
        (["--from_results", str(fa), "--set", "env.randomization.push_robots=false"], "takes only --out"),
        (["--from_results", str(fa), "--num_envs", "8"], "takes only --out"),
    ]
    for argv, msg in bad:
        capsys.readouterr()
        assert evaluate.main(argv) == 2, argv
        assert msg in capsys.readouterr().err, argv
    assert fa.read_text() == json_a  # the refused merge into a/ left its results.json as it was


def test_command_range_bounds_the_evaluation_commands(runs, tmp_path, capsys):
    """``--command_range R``: vx, vy uniform in [-R, R] (respawned robots draw from the same range);
    recorded per run in results.json; R <= 0 is refused."""
    from cfg import teacher_env_cfg
    from envs.locomotion_env import CasbotLocomotionEnv
    from tests.conftest import quiet, small

    cfg = quiet(small(teacher_env_cfg(), num_envs=8))
    eval_env_overrides(8, 0, 0.4)(cfg)
    env = CasbotLocomotionEnv(cfg, "cpu")
    seen = []

    def policy(obs):  # records the command of each step; large random actions make robots fall and respawn
        seen.append(env.commands[:, :2].clone())
        return 0.8 * torch.randn(8, 12)

    evaluate_rollout(env, policy, 15, [0, 1], command_range=0.4)
    cmds = torch.stack(seen)  # (15, 8, 2): the commands each step was given
    assert cmds.abs().max() <= 0.4 and cmds.abs().max() > 0.2 and float(env.cmd_lin_range) == pytest.approx(0.4)
    run = ["--run", str(runs / "casbot_roa" / "r"), "--num_envs", "4", "--steps", "2", "--device", "cpu"]
    assert evaluate.main(run + ["--command_range", "0.4", "--out", str(tmp_path / "a")]) == 0
    rec = json.loads((tmp_path / "a" / "results.json").read_text())["runs"]["roa"][0]
    assert rec["command_range"] == 0.4
    assert list(rec["terrain"]["stairs"]["falls_by_cause"]) == ["low_base", "tilt", "base_contact"]
    assert all("faults_per_robot" in rec["terrain"][g] for g in EVAL_GROUPS)
    assert evaluate.main(run + ["--command_range", "0", "--out", str(tmp_path / "b")]) == 2
    assert "--command_range must be > 0" in capsys.readouterr().err


def test_every_run_is_evaluated_on_the_paper_terrain():
    """The default recipe trains on a flat level 0; its evaluation env has the paper's 5 cm steps,
    obstacles and rough noise from level 0 on, like a run trained under the paper's tables."""
    from cfg import paper_teacher_env_cfg, teacher_env_cfg

    cfg = teacher_env_cfg()
    assert cfg.terrain.stair_height[0] == cfg.terrain.obstacle_height[0] == cfg.terrain.rough_noise[0] == 0.0
    eval_env_overrides(8, 0)(cfg)
    paper = paper_teacher_env_cfg().terrain
    assert (cfg.terrain.stair_height, cfg.terrain.obstacle_height, cfg.terrain.rough_noise) == (
        paper.stair_height,
        paper.obstacle_height,
        paper.rough_noise,
    )
    assert paper.stair_height[0] == paper.obstacle_height[0] == paper.rough_noise[0] == 0.05


def test_training_curves_from_logs_only(runs, tmp_path):
    run = runs / "casbot_roa" / "r"
    assert evaluate.main(["--run", str(run), "--no_rollout", "--training_curves", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "training_curves.png").stat().st_size > 0
    assert terrain_level_curve(run)[0] == [0]  # one logged iteration


def test_scalar_curves_merge_event_files_later_wins(tmp_path):
    """A resumed run's second event file repeats iterations: its values win; several tags in one
    pass equal the per-tag reader; a tag no file has is empty."""
    import os

    from torch.utils.tensorboard import SummaryWriter

    from runs.report import scalar_curve, scalar_curves

    for i, (steps, offset) in enumerate(((range(0, 5), 0.0), (range(3, 7), 100.0))):
        w = SummaryWriter(log_dir=str(tmp_path), filename_suffix=f".{i}")
        for k in steps:
            w.add_scalar("a", k + offset, k)
            w.add_scalar("b", -k, k)
        w.close()
        f = max(tmp_path.glob("events.out.tfevents.*"), key=lambda p: p.stat().st_mtime_ns)
        os.utime(f, (1e9 + 10 * i, 1e9 + 10 * i))  # file order by modification time, as written
    curves = scalar_curves(tmp_path, ["a", "b", "missing"])
    assert curves["a"] == ([0, 1, 2, 3, 4, 5, 6], [0.0, 1.0, 2.0, 103.0, 104.0, 105.0, 106.0])
    assert curves["b"] == ([0, 1, 2, 3, 4, 5, 6], [0.0, -1.0, -2.0, -3.0, -4.0, -5.0, -6.0])
    assert curves["missing"] == ([], [])
    assert scalar_curve(tmp_path, "a") == curves["a"]


def test_time_to_bars_sums_iteration_time_to_the_first_iteration_at_each_bar(tmp_path, capsys):
    """``docs/scripts/time_to_bars.py`` by hand: a run of two event files (a resume), the first
    logging iterations 0-4 at 1.0 + 0.5 s each (iteration 0: 10.0 + 0.5 s, the JIT), the second
    every other iteration from 5 on (5, 7, 9 at 2.0 + 1.0 s, each standing for 2 iterations from 7
    on). The forward range reaches 1.0 at iteration 7: 10.5 + 4 x 1.5 + 3 + 2 x 3 = 25.5 s, 13.5 s
    of them in the files' first iterations (0 and 5); the level never reaches 8, best 3 at 9 (31.5 s)."""
    import os

    from torch.utils.tensorboard import SummaryWriter

    from tests.conftest import load_script

    ttb = load_script("docs/scripts/time_to_bars.py")
    for i, steps in enumerate((range(0, 5), range(5, 10, 2))):
        w = SummaryWriter(log_dir=str(tmp_path), filename_suffix=f".{i}")
        for k in steps:
            w.add_scalar("Perf/collection_time", 10.0 if k == 0 else 1.0 + i, k)
            w.add_scalar("Perf/learning_time", 0.5 * (1 + i), k)
            w.add_scalar("/commands/forward_range", 0.5 + 0.08 * k, k)
            w.add_scalar("/terrain/level", k / 3, k)
        w.close()
        f = max(tmp_path.glob("events.out.tfevents.*"), key=lambda p: p.stat().st_mtime_ns)
        os.utime(f, (1e9 + 10 * i, 1e9 + 10 * i))
    lines = ttb.report(tmp_path, [("/commands/forward_range", 1.0), ("/terrain/level", 8.0)], 3000)
    total = 10.5 + 4 * 1.5 + 3.0 + 2 * 3.0 + 2 * 3.0
    assert f"iterations 0-9, {total:.0f} s" in lines[0] and "14 s of it" in lines[0] and "2 event" in lines[0]
    assert "at iteration 7 (within 3000), 26 s (12 s without" in lines[1]
    assert "not reached; best 3.000 at iteration 9 (32 s" in lines[2]
    solo = ttb.report(tmp_path, [("/commands/forward_range", 1.0)], 3000, solo_s_per_it=0.5)
    assert solo[1].endswith("; alone at 0.5 s/it: 4 s)")  # iterations 0-7 alone: 8 x 0.5 s
    with pytest.raises(SystemExit):
        ttb.main([str(tmp_path), "--bar", "level8"])
    assert "expected TAG=NUMBER" in capsys.readouterr().err


def test_bench_curves_shifts_and_cuts_iterations(tmp_path, capsys):
    """``docs/scripts/bench_curves.load_runs``: ``@OFFSET`` moves a run's iterations, ``until``
    keeps those <= N (a tag with no point left is dropped); a bad spec or key is one clear error."""
    import json

    from tests.conftest import load_script

    curves = load_script("docs/scripts/bench_curves.py")
    path = tmp_path / "t.json"
    path.write_text(json.dumps({"card": "x", "a": {"x": [[0, 1.0], [10, 2.0], [20, 3.0]], "y": [[30, 9.0]]}}))
    runs = curves.load_runs([f"A={path}:a", f"B={path}:a@5"], ["x", "y", "z"], until=15)
    assert runs == {"A": {"x": [(0, 1.0), (10, 2.0)]}, "B": {"x": [(5, 1.0), (15, 2.0)]}}
    assert curves.load_runs([f"A={path}:a"], ["y"]) == {"A": {"y": [(30, 9.0)]}}
    with pytest.raises(ValueError, match="has no run 'b'; it has a"):
        curves.load_runs([f"A={path}:b"], ["x"])
    with pytest.raises(SystemExit):
        curves.main([f"A{path}:a", "--out", str(tmp_path / "o.png")])
    assert "expected LABEL=FILE:KEY[@OFFSET]" in capsys.readouterr().err


def test_seed_expansion():
    specs = ["tmp=logs/casbot_student/s{seed}", "roa=logs/casbot_roa/fixed"]
    assert expand_seeds(specs, ["0", "1"]) == [
        "tmp=logs/casbot_student/s0",
        "tmp=logs/casbot_student/s1",
        "roa=logs/casbot_roa/fixed",
    ]
    with pytest.raises(RunError, match="--seeds"):
        expand_seeds(specs, None)


def test_evaluate_rejects_a_folder_that_is_no_run(tmp_path, capsys):
    assert evaluate.main(["--run", str(tmp_path), "--no_rollout", "--out", str(tmp_path / "o")]) == 2
    assert "no config.json" in capsys.readouterr().err


def test_set_changes_every_rollout_env_and_refuses_what_evaluate_owns(runs, tmp_path, capsys):
    """``--set env.KEY=VALUE`` edits the rollout env after the run's own settings and is recorded;
    a base-height floor of 5 m makes every robot fall on every step (``low_base`` alone). Keys that
    evaluate.py sets itself, non-env keys and unknown fields are refused before any rollout."""
    run = ["--run", str(runs / "casbot_roa" / "r"), "--num_envs", "4", "--steps", "2", "--device", "cpu"]
    sets = ["--set", "env.termination.min_base_height=5.0", "--set", "env.randomization.push_robots=false"]
    assert evaluate.main(run + sets + ["--out", str(tmp_path / "a")]) == 0
    rec = json.loads((tmp_path / "a" / "results.json").read_text())["runs"]["roa"][0]
    assert rec["overrides"] == ["env.termination.min_base_height=5.0", "env.randomization.push_robots=false"]
    for g in EVAL_GROUPS:  # one robot per type, 2 steps, a fall on each
        assert rec["terrain"][g]["falls_per_robot"] == 2.0
        assert rec["terrain"][g]["falls_by_cause"]["low_base"] == 2.0
    assert rec["split_types"] is False
    split = ["--split_types", "--num_envs", "6", "--out", str(tmp_path / "s")]  # one robot per type
    assert evaluate.main(run + sets + split) == 0
    rec = json.loads((tmp_path / "s" / "results.json").read_text())["runs"]["roa"][0]
    assert rec["split_types"] is True and list(rec["terrain"]) == list(SPLIT_GROUPS)
    assert all(rec["terrain"][g]["falls_per_robot"] == 2.0 and rec["terrain"][g]["robots"] == 1 for g in SPLIT_GROUPS)
    table = (tmp_path / "s" / "table.md").read_text()
    assert "| falls per robot | stairs_down |" in table and "| stairs |" not in table
    capsys.readouterr()
    for bad, msg in (
        ("env.seed=4", "evaluate.py sets it itself (--seed)"),
        ("env.commands.init_lin_vel=0.5", "(--command_range)"),
        ("agent.algorithm.gamma=0.9", "env settings only"),
        ("env.termination.max_tlt=0.5", "did you mean max_tilt"),
        ("env.terrain.rough_noise=[0.0,0.0]", "every run is evaluated on the paper's terrain"),
    ):
        out = tmp_path / bad.split("=")[0]
        assert evaluate.main(run + ["--set", bad, "--out", str(out)]) == 2
        assert msg in capsys.readouterr().err
        assert not out.exists()


def test_falls_by_command_bins_every_step_by_its_commanded_speed(runs, capsys):
    """``docs/scripts/falls_by_command.py``: with a 5 m base-height floor every step falls, so each
    bin that holds time has exactly 60 / dt falls per robot-minute, and the robot-minutes of the 6
    types add up to robots x steps x dt."""
    falls_by_command = load_script("docs/scripts/falls_by_command.py")

    run = str(runs / "casbot_roa" / "r")
    floor = ["--set", "env.termination.min_base_height=5.0"]
    argv = [run, "--num_envs", "12", "--steps", "5", "--levels", "0", "1"] + floor
    assert falls_by_command.main(argv) == 0
    out = capsys.readouterr().out
    assert "stairs_down" in out and "1.5-2.2 m/s" in out
    from cfg import get_task
    from envs.locomotion_env import CasbotLocomotionEnv
    from tests.conftest import quiet, small

    cfg = quiet(small(get_task("casbot_roa").env_cfg(), num_envs=12))
    eval_env_overrides(12, 0)(cfg)
    cfg.termination.min_base_height = 5.0
    env = CasbotLocomotionEnv(cfg, "cpu")
    table = falls_by_command.falls_by_command(env, lambda obs: torch.zeros(12, 12), 5, [0, 1], 1.5)
    assert list(table) == list(SPLIT_GROUPS)
    cells = [c for v in table.values() for c in v["bins"] if c[1] > 0]
    for v in table.values():  # every fall has one lean
        assert sum(v["lean"].values()) == sum(f for f, _ in v["bins"])
    # lean by hand: pitched forward 0.3 rad at yaw 90 deg, so leaning along world +y = heading +x
    c1, s1, c2, s2 = math.cos(math.pi / 4), math.sin(math.pi / 4), math.cos(0.15), math.sin(0.15)
    quat = torch.tensor([[c1 * c2, -s1 * s2, c1 * s2, c2 * s1]]).expand(3, 4)  # (yaw +90 deg) x (pitch +0.3 rad)
    cmd = torch.tensor([[1.0, 0.0], [0.0, 1.0], [-2.0, 0.0]])
    cos = falls_by_command.lean_against_command(quat, torch.full((3,), math.pi / 2), cmd)
    assert torch.allclose(cos, torch.tensor([1.0, 0.0, -1.0]), atol=1e-4)
    assert all(f / t == pytest.approx(60.0 / env.dt) for f, t in cells)
    assert sum(t for _, t in cells) == pytest.approx(12 * 5 * env.dt / 60.0)
    assert falls_by_command.main([run, "--set", "env.seed=1"]) == 2
    assert "evaluate.py sets it itself" in capsys.readouterr().err


def test_footholds_classes_spheres_and_counts_the_steps_before_each_fall(runs, capsys):
    """``docs/scripts/footholds.py``: the class of a foot from its 4 spheres' clearances by hand,
    the window before falls by hand, and two rollouts: under a 5 m base-height floor every step
    falls, so every loaded foot-step lies before a fall; robots standing on their level-0 spawn
    platforms (zero actions, the default pose) have all 4 spheres of their loaded feet on the ground."""
    footholds = load_script("docs/scripts/footholds.py")

    # toe, toe, heel, heel clearance beyond the tolerance: > 0 is over a drop
    clearance = torch.tensor(
        [
            [-0.01, -0.01, -0.01, -0.01],
            [0.03, -0.01, -0.01, -0.01],
            [-0.01, -0.01, -0.01, 0.02],
            [0.01, -0.01, 0.05, -0.01],
        ]
    )
    assert footholds.foothold_class(clearance).tolist() == [0, 1, 2, 3]
    assert [footholds.CLASSES[c] for c in (1, 2)] == ["heel_only", "toe_only"]
    falls = torch.zeros(8, 2, dtype=torch.bool)
    falls[5, 0] = falls[1, 1] = falls[7, 1] = True
    before = footholds.window_before(falls, 3)
    assert before[:, 0].tolist() == [False, False, False, True, True, True, False, False]
    assert before[:, 1].tolist() == [True, True, False, False, False, True, True, True]
    lead = footholds.window_before(falls, 2, lead=2)  # the steps t - 3 .. t - 2
    assert lead[:, 0].tolist() == [False, False, True, True, False, False, False, False]
    assert lead[:, 1].tolist() == [False, False, False, False, True, True, False, False]

    from cfg import get_task
    from envs.locomotion_env import CasbotLocomotionEnv
    from tests.conftest import quiet, small

    def env_of(floor: bool) -> CasbotLocomotionEnv:
        cfg = quiet(small(get_task("casbot_roa").env_cfg(), num_envs=12))
        eval_env_overrides(12, 0)(cfg)
        cfg.termination.min_base_height = 5.0 if floor else cfg.termination.min_base_height
        return CasbotLocomotionEnv(cfg, "cpu")

    stand = lambda obs: torch.zeros(12, 12)  # noqa: E731
    table = footholds.footholds_before_falls(env_of(True), stand, 6, [0, 1], 1.5, 5.0, 0.02, 0.1)
    assert list(table) == list(SPLIT_GROUPS)
    assert sum(v["falls"] for v in table.values()) == 12 * 6
    assert all(v["before_falls"] == v["all"] for v in table.values())
    table = footholds.footholds_before_falls(env_of(False), stand, 25, [0], 0.0, 100.0, 0.01, 0.5)
    counts = torch.tensor([v["all"] for v in table.values()]).sum(0)
    assert counts.sum() > 12 * 10 and counts[0] >= 0.95 * counts.sum()  # loaded, and flat on the platform
    run = str(runs / "casbot_roa" / "r")
    argv = [run, "--num_envs", "12", "--steps", "5", "--levels", "0", "--set", "env.termination.min_base_height=5.0"]
    assert footholds.main(argv) == 0
    assert "stairs_down" in capsys.readouterr().out


def test_held_gait_health_of_the_shipped_teacher(tmp_path):
    """``--held``: one record per run and command in held.json and a row each in held.md; the shipped
    teacher stays up and walks faster under the faster of two held forward commands (one env build,
    a fresh episode per command)."""
    out = tmp_path / "held"
    argv = ["--run", "shipped=resources/teachers/casbot_teacher", "--held", "0.3", "0.8"]
    assert evaluate.main(argv + ["--device", "cpu", "--num_envs", "4", "--steps", "150", "--out", str(out)]) == 0
    rows = json.loads((out / "held.json").read_text())["rows"]
    assert [(r["method"], r["vx"]) for r in rows] == [("shipped", 0.3), ("shipped", 0.8)]
    assert all(r["falls"] == 0 for r in rows)
    assert 0.1 < rows[0]["speed"] < rows[1]["speed"]
    assert all(0.0 <= r["torque_at_limit"] <= 1.0 and r["foot_force_p50"] <= r["foot_force_p90"] for r in rows)
    assert len((out / "held.md").read_text().splitlines()) == 2 + len(rows)


def test_diagnostics_hold_forward_then_full_commands_else_their_own():
    """``--forward VX ...`` holds (vx, 0, 0) commands, each ``--command VX VY YAW`` one more, in that
    order; without either a script holds its own list."""
    import argparse

    from runs.diagnostics import add_held_commands, held_commands

    p = argparse.ArgumentParser()
    add_held_commands(p)
    a = p.parse_args(["--forward", "0.5", "1.0", "--command", "-0.5", "0", "0", "--command", "0", "0.5", "0.2"])
    assert held_commands(a, [[9.0, 9.0, 9.0]]) == [[0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [-0.5, 0.0, 0.0], [0.0, 0.5, 0.2]]
    assert held_commands(p.parse_args([]), [[1.0, 0.0, 0.0]]) == [[1.0, 0.0, 0.0]]
    with pytest.raises(SystemExit):
        p.parse_args(["--command", "0.5", "0"])  # three numbers or none


# ---------------------------------------------------------------------- bad rollout inputs
def _one_error(capsys, *expected: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:"), err
    for e in expected:
        assert e in err[0], err
    return err[0]


def test_play_and_evaluate_refuse_bad_counts_and_env_values(tmp_path, capsys):
    """play.py and evaluate.py: a --set value the env refuses, --num_envs below 1 (0 is no default),
    --steps below 1 and --held --steps within the warm-up each give one error line, exit 2, and no
    output folder."""
    import play

    pack = "resources/teachers/casbot_teacher"
    base = ["--load_run", pack, "--device", "cpu"]
    for argv, msg in (
        (["--num_envs", "-3"], "--num_envs must be >= 1, got -3"),
        (["--num_envs", "0"], "--num_envs must be >= 1, got 0"),
        (["--steps", "-1"], "--steps must be >= 1, got -1"),
        (["--num_envs", "1", "--set", "env.terrain.kind=lava"], "invalid env config: terrain kind must be"),
    ):
        assert play.main(base + argv) == 2, argv
        _one_error(capsys, msg)
    out = tmp_path / "out"
    ev = ["--run", pack, "--device", "cpu", "--out", str(out)]
    for argv, msg in (
        (["--num_envs", "0"], "--num_envs must be >= 1, got 0"),
        (["--steps", "-1"], "--steps must be >= 1"),
        (["--held", "0.5", "--steps", "50"], "--steps must exceed the 50 warm-up steps"),
        (["--num_envs", "4", "--steps", "2", "--set", "env.terrain.kind=lava"], "invalid env config"),
    ):
        assert evaluate.main(ev + argv) == 2, argv
        _one_error(capsys, msg)
        assert not out.exists(), argv


def test_rollouts_report_a_broken_run_record(tmp_path, capsys):
    """A config.json that is no JSON names the JSON error (not "--task is needed"); one whose agent
    section is missing or of the wrong type is refused by name; one error line, exit 2, each."""
    import shutil

    import play

    run = tmp_path / "run"
    shutil.copytree("resources/teachers/casbot_teacher", run)
    good = json.loads((run / "config.json").read_text())
    argv = ["--load_run", str(run), "--device", "cpu", "--num_envs", "1", "--steps", "1"]
    (run / "config.json").write_text('{"task": "casbot_teacher",')
    assert play.main(argv) == 2
    _one_error(capsys, "is not valid JSON")
    for agent, msg in (
        (None, "has no agent section"),
        ([1, 2], "has no agent section"),
        ({**good["agent"], "actor": "MLPModel"}, "the agent section does not build"),
        ({k: v for k, v in good["agent"].items() if k != "algorithm"}, "the agent section misses 'algorithm'"),
    ):
        record = dict(good)
        if agent is None:
            record.pop("agent")
        else:
            record["agent"] = agent
        (run / "config.json").write_text(json.dumps(record))
        assert play.main(argv) == 2, agent
        _one_error(capsys, msg)
