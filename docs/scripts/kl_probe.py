"""How far one PPO step moves a run's policy: the mean KL of every mini-batch at a fixed learning rate.

rsl-rl's adaptive schedule divides the learning rate by 1.5 (floor 1e-5) after every mini-batch
whose mean KL between the rollout's and the updated policy exceeds 2 x ``desired_kl``, and
multiplies it by 1.5 below ``desired_kl / 2``. This script resumes a *copy* of a run (the run itself
is not touched) at ``--num_envs``, pins the learning rate at ``--lr`` before every optimiser step,
trains ``--iterations`` iterations and prints, per iteration, the KL of its first, median and
largest mini-batch (the first is 0: rollout and update see the same policy).

    python docs/scripts/kl_probe.py /tmp/s20cpu/casbot_teacher/s20u_cpu --num_envs 64
    python docs/scripts/kl_probe.py /tmp/s20cpu/casbot_teacher/s20u_cpu --num_envs 512
"""

import argparse
import json
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import train  # noqa: E402
from tmp_rsl.teacher import latest_checkpoint  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a run folder (config.json, model_*.pt), adaptive schedule")
    p.add_argument("--num_envs", type=int, default=64)
    p.add_argument("--lr", type=float, default=1e-5, help="learning rate held before every step")
    p.add_argument("--iterations", type=int, default=3)
    p.add_argument("--device", default="cpu")
    a = p.parse_args()
    recorded = json.loads((a.run / "config.json").read_text())
    if recorded["agent"]["algorithm"].get("schedule") != "adaptive":
        sys.exit(f"{a.run}: its learning-rate schedule is not adaptive, so PPO computes no KL to probe")
    ckpt = latest_checkpoint(a.run)
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / recorded["task"] / "probe"
        run.mkdir(parents=True)
        shutil.copy(a.run / "config.json", run / "config.json")
        shutil.copy(ckpt, run / ckpt.name)
        argv = ["--task", recorded["task"], "--device", a.device, "--num_envs", str(a.num_envs), "--log_root", tmp]
        runner, _, _ = train.build(train.parse_args([*argv, "--resume", "--load_run", "probe"]))
        alg = runner.alg
        kls: list[float] = []
        kl_of = alg.actor.get_kl_divergence

        def logged_kl(old, new):
            kl = kl_of(old, new)
            kls.append(float(kl.mean()))
            return kl

        step = alg.optimizer.step

        def pinned_step(*args, **kwargs):
            for group in alg.optimizer.param_groups:
                group["lr"] = a.lr
            return step(*args, **kwargs)

        alg.actor.get_kl_divergence = logged_kl
        alg.optimizer.step = pinned_step
        runner.learn_for(a.iterations, init_at_random_ep_len=True)
    per = len(kls) // a.iterations
    batch = a.num_envs * runner.cfg["num_steps_per_env"] // alg.num_mini_batches
    print(f"{ckpt}: {a.num_envs} envs, mini-batches of {batch} samples, {per} per iteration, lr {a.lr:g}")
    for i in range(a.iterations):
        k = kls[i * per : (i + 1) * per]
        print(f"  iteration {i}: KL first {k[0]:.4f}, median {statistics.median(k):.4f}, max {max(k):.4f}")


if __name__ == "__main__":
    main()
