"""Multi-GPU code paths that can be tested without GPUs: rank setup of a training run and the reduction
of tmp_rsl's own parameters (discriminator, ROA adaptation module) over 2 CPU processes (gloo)."""

from __future__ import annotations

import pytest
import torch
import torch.multiprocessing as mp

import train
from runs import RunError
from runs.training import distributed_setup


def _setup(distributed: bool = False, run_name: str | None = None) -> tuple[int, int, int]:
    return distributed_setup(distributed, device=None, resume=False, run_name=run_name)


def test_single_process_needs_nothing(monkeypatch):
    for k in ("WORLD_SIZE", "RANK", "LOCAL_RANK"):
        monkeypatch.delenv(k, raising=False)
    assert _setup() == (0, 1, 0)


def test_torchrun_without_flag_and_flag_without_gpu_fail_clearly(monkeypatch):
    monkeypatch.setenv("WORLD_SIZE", "2")
    monkeypatch.setenv("RANK", "1")
    monkeypatch.setenv("LOCAL_RANK", "1")
    with pytest.raises(RunError, match="pass --distributed"):
        _setup()
    with pytest.raises(RunError, match="needs CUDA"):
        _setup(distributed=True, run_name="r")


def test_cli_reports_the_distributed_error(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("WORLD_SIZE", "2")
    rc = train.main(["--task", "casbot_teacher", "--distributed", "--run_name", "r", "--log_root", str(tmp_path)])
    assert rc == 2 and "needs CUDA" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing written


def test_env_offset_spreads_terrain_columns():
    from cfg import teacher_env_cfg
    from envs.locomotion_env import CasbotLocomotionEnv
    from tests.conftest import small

    cfg = small(teacher_env_cfg(), num_envs=4)
    cfg.env_id_offset = 6  # rank 1 of 4-env ranks would be 4; any offset shifts the columns
    env = CasbotLocomotionEnv(cfg, "cpu")
    assert env.terrain_cols.tolist() == [(i + 6) % cfg.terrain.num_terrains for i in range(4)]


def _worker(rank: int, world: int, init_file: str, out: dict) -> None:
    torch.distributed.init_process_group("gloo", init_method=f"file://{init_file}", rank=rank, world_size=world)
    from types import SimpleNamespace

    from tmp_rsl.algorithms.tmp_student import TMPStudent
    from tmp_rsl.modules import Discriminator

    torch.manual_seed(0)
    d = Discriminator(6, 2, [8], "elu")
    for p in d.mlp.parameters():
        p.grad = torch.full_like(p, float(rank + 1))  # rank 0: 1, rank 1: 2 -> mean 1.5
    alg = SimpleNamespace(discriminator=d, gpu_world_size=world, grad_reduce_bucket_mb=1.0)
    TMPStudent.reduce_discriminator(alg)
    out[rank] = [p.grad.clone() for p in d.mlp.parameters()]
    torch.distributed.destroy_process_group()


def _on_two_ranks(worker, init_file: str) -> dict:
    """``worker(rank, 2, init_file, out)`` in 2 CPU processes; ``{rank: what it put in out[rank]}``."""
    with mp.Manager() as m:
        out = m.dict()
        mp.spawn(worker, args=(2, init_file, out), nprocs=2, join=True)
        return dict(out)


def test_discriminator_gradients_are_averaged_over_ranks(tmp_path):
    grads = _on_two_ranks(_worker, str(tmp_path / "pg"))
    for r in (0, 1):
        assert all(torch.allclose(g, torch.full_like(g, 1.5)) for g in grads[r])


class _CountingEnv:
    """A VecEnv stand-in for the reduction arithmetic of ``AtomicOnPolicyRunner.evaluate``: rank r has
    ``r + 2`` worlds, logs ``/health/speed_ratio`` = r + 1 every step and one fall per step on rank 1."""

    def __init__(self, rank: int):
        from tensordict import TensorDict

        self.rank, self.num_envs, self.device = rank, rank + 2, "cpu"
        self.obs = TensorDict({"policy": torch.zeros(self.num_envs, 3)}, batch_size=[self.num_envs])
        self.terminated = torch.zeros(self.num_envs, dtype=torch.bool)

    def get_observations(self):
        return self.obs

    def step(self, actions):
        self.terminated[:] = False
        self.terminated[0] = self.rank == 1
        log = {"/health/speed_ratio": torch.tensor(float(self.rank + 1)), "/rew/x": torch.tensor(9.0)}
        z = torch.zeros(self.num_envs)
        return self.obs, z, self.terminated.clone(), {"log": log, "time_outs": z.bool()}


def _eval_worker(rank: int, world: int, init_file: str, out: dict) -> None:
    torch.distributed.init_process_group("gloo", init_method=f"file://{init_file}", rank=rank, world_size=world)
    from types import SimpleNamespace

    from tmp_rsl.runners import AtomicOnPolicyRunner

    modes = []
    alg = SimpleNamespace(
        eval_mode=lambda: modes.append("eval"),
        train_mode=lambda: modes.append("train"),
        get_policy=lambda: lambda obs: torch.zeros(obs.batch_size[0], 1),
    )
    stats = SimpleNamespace(skip_env_step=lambda rewards, dones: None)
    runner = SimpleNamespace(alg=alg, env=_CountingEnv(rank), episode_stats=stats, device="cpu", is_distributed=True)
    out[rank] = (AtomicOnPolicyRunner.evaluate(runner, 5, warmup=1), modes)
    torch.distributed.destroy_process_group()


def test_evaluate_reduces_over_ranks(tmp_path):
    """Distributed (2 CPU processes, gloo), every rank gets the same ``Eval`` numbers: the ranks' step
    means averaged (speed 1 and 2 -> 1.5) and the falls over all worlds (4 counted steps x 1 fall on
    rank 1's 3 worlds, over 2 + 3 worlds -> 0.8 per robot); only ``/health/`` scalars are kept."""
    res = _on_two_ranks(_eval_worker, str(tmp_path / "pg_eval"))
    for r in (0, 1):
        got, modes = res[r]
        assert got == {"/health/speed_ratio": pytest.approx(1.5), "falls_per_robot": pytest.approx(0.8)}
        assert modes == ["eval", "train"]
