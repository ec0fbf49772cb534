"""train.py end to end on the CPU: runs, checkpoints, resumes, rejects bad input."""

import subprocess
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parent.parent
FAST = ["--device", "cpu", "--num_envs", "4", "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[32, 32]"]


def train(*args, log_root):
    return subprocess.run(
        [sys.executable, str(ROOT / "train.py"), *args, "--log_root", str(log_root)],
        capture_output=True, text=True, cwd=ROOT, timeout=600,
    )


def test_train_checkpoint_and_resume(tmp_path):
    first = train("--task", "a1_flat", "--max_iterations", "2", "--run_name", "t", *FAST, log_root=tmp_path)
    assert first.returncode == 0, first.stderr[-3000:]
    run_dir = next((tmp_path / "a1_flat").iterdir())
    assert (run_dir / "config.yaml").is_file()
    ckpt = run_dir / "model_1.pt"
    assert ckpt.is_file()
    state = torch.load(ckpt, weights_only=False)
    assert state["iter"] == 1 and state["infos"]["task"] == "a1_flat"
    assert "Learning iteration 1/2" in first.stdout

    resumed = train("--task", "a1_flat", "--max_iterations", "2", "--resume", "latest", *FAST, log_root=tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "resumed from" in resumed.stdout and "at iteration 2" in resumed.stdout
    assert "Learning iteration 3/4" in resumed.stdout
    assert (run_dir / "model_3.pt").is_file()
    assert not list(run_dir.glob("*.tmp*"))


def test_unknown_task_fails_clearly(tmp_path):
    r = train("--task", "a1_moon", *FAST, log_root=tmp_path)
    assert r.returncode == 2
    assert "unknown task 'a1_moon'" in r.stderr and "a1_flat" in r.stderr
    assert "Traceback" not in r.stderr


def test_unknown_config_key_fails_clearly(tmp_path):
    r = train("--task", "a1_flat", "--set", "rewards_task=1", *FAST, log_root=tmp_path)
    assert r.returncode == 2
    assert "unknown config key 'rewards_task'" in r.stderr and "rewards" in r.stderr


def test_bad_reward_name_fails_clearly(tmp_path):
    r = train("--task", "a1_flat", *FAST[:4], "--set", "rewards.speedy=1.0", log_root=tmp_path)
    assert r.returncode == 2 and "unknown reward term" in r.stderr


def test_list_tasks(tmp_path):
    r = train("--list", log_root=tmp_path)
    assert r.returncode == 0 and "a1_flat" in r.stdout


def test_user_module_registers_a_task(tmp_path):
    module = tmp_path / "my_tasks.py"
    module.write_text(
        "import torch\n"
        "from lap_warp.registry import register_task\n"
        "from lap_warp.rewards import reward_term\n"
        "from tasks.a1_flat import A1Flat, a1_flat_cfg\n"
        "class A1Still(A1Flat):\n"
        "    @reward_term\n"
        "    def still(self):\n"
        "        return torch.exp(-self.joint_vel.square().sum(-1))\n"
        "def cfg():\n"
        "    c = a1_flat_cfg()\n"
        "    c.rewards = {'still': 1.0}\n"
        "    return c\n"
        "register_task('a1_still', A1Still, cfg)\n"
    )
    r = train("--import", str(module), "--task", "a1_still", "--max_iterations", "1", *FAST, log_root=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "still" in r.stdout


def test_runs_started_in_the_same_second_get_folders_of_their_own(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    from lap_warp.rl import new_run_dir

    # A sweep's parallel jobs start together and stamp the same second: each must log apart.
    with ThreadPoolExecutor(8) as pool:
        dirs = list(pool.map(lambda _: new_run_dir(tmp_path / "a1_flat", "2026-12-15_15-35-40_s0"), range(16)))
    assert len(set(dirs)) == 16 and all(d.is_dir() for d in dirs)
    assert sorted(d.name for d in dirs)[:2] == ["2026-12-15_15-35-40_s0", "2026-12-15_15-35-40_s0_10"]
    assert new_run_dir(tmp_path / "a1_flat", "other").name == "other"
