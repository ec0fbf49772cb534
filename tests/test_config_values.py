"""Values of the right type that mean nothing (ranges, choices, empty lists, a run
folder outside the log root, more worlds than memory) are refused by the front
ends in one line with exit code 2, before anything is written."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TRAIN = ["--task", "a1_flat", "--device", "cpu", "--num_envs", "4", "--max_iterations", "1"]
PLAY = ["--task", "a1_flat", "--device", "cpu", "--num_envs", "2", "--steps", "10"]

# (front end, arguments, what the error line says)
BAD_VALUES = [
    ("train", ["--set", "runner.learning_rate=-1"], "runner.learning_rate must be > 0"),
    ("train", ["--set", "runner.learning_rate=.inf"], "runner.learning_rate must be > 0 and finite"),
    ("train", ["--set", "runner.activation=sigmoidx"], "runner.activation must be one of elu"),
    ("train", ["--set", "runner.schedule=linear"], "runner.schedule must be one of adaptive, fixed"),
    ("train", ["--set", "runner.hidden_dims=[]"], "runner.hidden_dims must be a non-empty list"),
    ("train", ["--set", "runner.hidden_dims=[64, 0]"], "runner.hidden_dims must be a non-empty list of values >= 1"),
    ("train", ["--set", "runner.num_steps_per_env=0"], "runner.num_steps_per_env must be >= 1"),
    ("train", ["--set", "runner.gamma=1.5"], "runner.gamma must be in [0.0, 1.0]"),
    ("train", ["--set", "runner.num_mini_batches=100"], "runner.num_mini_batches 100 is more than the 4 x 24 samples"),
    ("train", ["--set", "sim.timestep=0"], "sim.timestep must be > 0"),
    ("train", ["--set", "sim.decimation=0"], "sim.decimation must be >= 1"),
    ("train", ["--set", "sim.njmax=0"], "sim.njmax must be >= 1"),
    ("train", ["--set", "env.episode_length=0"], "env.episode_length must be >= 1"),
    ("train", ["--num_envs", "0"], "env.num_envs must be >= 1"),
    ("train", ["--set", "eval.at=[0.5, 2]"], "eval.at must be a list of values in (0, 1]"),
    ("train", ["--set", "events.start_state.params.from_demo_prob=-0.1"],
     "events.start_state.params.from_demo_prob must be in [0.0, 1.0]"),
    ("train", ["--set", "events.start_state.params.height_noise=-0.01"],
     "events.start_state.params.height_noise must be >= 0.0"),
    ("train", ["--set", "init_state.joint_pos_noise=0.2"],
     "config key 'init_state' has moved to events.start_state.params"),
    ("train", ["--set", "env.phase_cycle=80"], "config key 'env.phase_cycle' has moved to commands.phase"),
    ("train", ["--set", "commands.phase={func: phase_clock, params: {cycle: 1}}"],
     "phase_clock's cycle must be an integer >= 2"),
    ("train", ["--set", "events.start_state=null"], "no reset event writes the start state"),
    ("train", ["--set", "events.friction={func: foot_friction, params: {scale_range: [1.3, 0.7]}}"],
     "foot_friction's scale_range must be [low, high] with 0 < low <= high"),
    ("train", ["--set", "rewards.task=.nan"], "rewards.task.weight: NaN is not a valid value"),
    ("train", ["--run_name", "../../../escaped"], "--run_name must be a plain name"),
    ("train", ["--num_envs", "100000000"], "100000000 worlds need about"),
    ("train", ["--set", "runner.learning_rat=0.1"], "(did you mean 'learning_rate'?)"),
    ("play", ["--video_fps", "nan"], "--video_fps must be > 0 and finite"),
    ("play", ["--video_fps", "0"], "--video_fps must be > 0 and finite"),
    ("play", ["--steps", "0"], "--steps must be >= 1"),
    ("play", ["--set", "sim.timestep=-0.002"], "sim.timestep must be > 0"),
]


def _front_end(name: str):
    spec = importlib.util.spec_from_file_location(f"{name}_values_cli", ROOT / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main


@pytest.mark.parametrize("front_end, extra, says", BAD_VALUES, ids=[" ".join(c[1]) for c in BAD_VALUES])
def test_a_meaningless_value_is_one_line_and_writes_nothing(front_end, extra, says, tmp_path, capsys):
    from lap_warp.cli_args import run_main

    base = TRAIN if front_end == "train" else PLAY + ["--out", str(tmp_path / "out")]
    # --set takes every KEY=VALUE up to the next flag: the case's own --set comes after the base's flags.
    argv = [*base, "--log_root", str(tmp_path / "logs"), *extra]
    main = _front_end(front_end)
    with pytest.raises(SystemExit) as e:
        run_main(lambda: main(argv))
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2, err
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    assert says in err, err
    assert not list(tmp_path.rglob("*")), "something was written"


def test_the_memory_estimate_bounds_what_mujoco_warp_allocates():
    """world_bytes is an upper estimate of make_data's bytes per world, and not a wild one."""
    import dataclasses

    import mujoco
    import mujoco_warp as mjw
    import warp as wp

    from lap_warp.sim.capacity import world_bytes

    def data_bytes(mjm, nworld, nconmax, njmax):
        seen, total = set(), 0

        def walk(obj):
            nonlocal total
            for f in dataclasses.fields(obj):
                value = getattr(obj, f.name)
                if isinstance(value, wp.array) and id(value) not in seen:
                    seen.add(id(value))
                    total += value.capacity
                elif dataclasses.is_dataclass(value):
                    walk(value)

        with wp.ScopedDevice("cpu"):
            walk(mjw.make_data(mjm, nworld=nworld, nconmax=nconmax, njmax=njmax))
        return total

    for model, nconmax, njmax in (("robots/a1/a1.xml", 95, 330), ("robots/h1/h1.xml", 102, 318),
                                  ("robots/a1/a1.xml", 400, 1200)):
        mjm = mujoco.MjModel.from_xml_path(str(ROOT / model))
        measured = (data_bytes(mjm, 3, nconmax, njmax) - data_bytes(mjm, 1, nconmax, njmax)) / 2
        estimate = world_bytes(mjm, nconmax, njmax)
        assert measured <= estimate <= 2.5 * measured, (model, measured, estimate)


def test_worlds_past_the_memory_are_refused_before_any_is_made():
    import mujoco

    from lap_warp.errors import LapWarpError
    from lap_warp.sim.capacity import check_memory, free_memory, world_bytes

    mjm = mujoco.MjModel.from_xml_path(str(ROOT / "robots/a1/a1.xml"))
    free, _ = free_memory("cpu")
    fits = max(1, free // world_bytes(mjm, 95, 330) // 2)
    check_memory(mjm, fits, 95, 330, "cpu")  # half the memory: passes
    with pytest.raises(LapWarpError, match="worlds need about .* GiB of physics data"):
        check_memory(mjm, 4 * fits, 95, 330, "cpu")


def test_near_miss_names_get_a_did_you_mean():
    from lap_warp.config import did_you_mean
    from lap_warp.errors import LapWarpError
    from lap_warp.mdp.registry import TermTable
    from lap_warp.registry import get_task

    with pytest.raises(LapWarpError) as e:
        get_task("a1_flt")
    assert "did you mean 'a1_flat'" in str(e.value) and "--list" in str(e.value)
    assert len(str(e.value)) < 200  # the whole list is behind --list, not in the error
    table = TermTable("observation")

    @table.term
    def joint_pos_rel(task, robot):
        return None

    with pytest.raises(LapWarpError, match="did you mean 'joint_pos_rel'"):
        table.resolve("joint_pos_rell", {}, "observations.policy.joint_pos")
    assert did_you_mean("zzzz", ["a1_flat"]) == ""


def _run(name: Path, it: int, finished: bool, mtime: float) -> Path:
    import os

    name.parent.mkdir(parents=True, exist_ok=True)
    name.mkdir()
    for i in range(it + 1):
        (name / f"model_{i}.pt").write_bytes(b"")
    if finished:
        (name / "finished.json").write_text("{}")
        os.utime(name / "finished.json", (mtime, mtime))
    os.utime(name, (mtime, mtime))
    return name


def test_latest_is_the_newest_finished_run_and_says_so(tmp_path):
    from lap_warp.learn.rl import find_checkpoint

    done = _run(tmp_path / "a1_flat" / "2026-01-01_done", 299, True, 1000.0)
    _run(tmp_path / "a1_flat" / "2026-01-02_cut", 6, False, 2000.0)
    said = []
    assert find_checkpoint("latest", tmp_path, "a1_flat", finished_only=True, notify=said.append) \
        == done / "model_299.pt"
    assert len(said) == 1 and "2026-01-01_done" in said[0] and "1 newer unfinished" in said[0], said
    # Resuming takes the newest run, finished or not, and says so too.
    said.clear()
    assert find_checkpoint("latest", tmp_path, "a1_flat", notify=said.append).name == "model_6.pt"
    assert "unfinished" in said[0]
    # No run finished: the newest, named as unfinished.
    other = tmp_path / "other"
    _run(other / "a1_flat" / "cut", 3, False, 1000.0)
    said.clear()
    assert find_checkpoint("latest", other, "a1_flat", finished_only=True, notify=said.append).name == "model_3.pt"
    assert "no run of a1_flat finished" in said[0]


def test_progress_lines_give_the_rate_and_an_eta_then_the_total():
    from lap_warp.output.rollout import Progress

    now = [0.0]
    lines = []
    progress = Progress("warp rollout", 1000, first_s=2.0, every_s=10.0, clock=lambda: now[0],
                        out=lambda line, **_: lines.append(line))
    for step in range(1, 1001):
        now[0] = 5.0 + 0.1 * step  # a first step of 5 s (compilation), then 10 steps/s
        progress(step)
    assert lines[0] == "[lap-warp] warp rollout: 21/1000 steps, 10.0 steps/s, ETA 0:01:37", lines
    assert len(lines) == 1 + 9 + 1  # the first after 2 s, then every 10 s, then the total
    assert lines[-1] == "[lap-warp] warp rollout: 1000 steps in 105.0 s"


def test_warp_starts_without_the_cuda_driver_line():
    probe = "import warp; warp.config.quiet = True; warp.init()"
    raw = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    if "NVIDIA CUDA driver" not in raw.stderr:
        pytest.skip("Warp finds a CUDA driver here: it prints no such line")
    quiet = subprocess.run([sys.executable, "-c", "from lap_warp.sim import init_warp; init_warp(); "
                            "import warp; print(warp.get_device('cpu'))"], capture_output=True, text=True, timeout=120)
    assert quiet.returncode == 0 and quiet.stdout.strip() == "cpu", quiet.stderr
    assert "NVIDIA CUDA driver" not in quiet.stderr, quiet.stderr
