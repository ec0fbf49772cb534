"""Exports a deployment stack can use: the metadata, scene.xml, and the runner that
needs only the files (lap_warp/tools/deploy_mujoco/), against play.py --engine mujoco."""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from lap_warp.errors import LapWarpError
from lap_warp.output.commands import check_command, parse_schedule
from lap_warp.output.metadata import CONTEXT_KEYS, TABLE_KEYS
from lap_warp.registry import get_task

ROOT = Path(__file__).resolve().parent.parent
RUNNER = ROOT / "lap_warp" / "tools" / "deploy_mujoco"
STEPS = 50
TOL = 1e-5
TASKS = ("a1_flat_latent", "h1_walk_latent_style", "a1x2_rod_latent_style", "a1_velocity")
# The A1 exports run a schedule: the commands change within the compared steps (the velocity task's
# body-frame command, yaw rate included, held in its term).
SCHEDULE = "# time vx vy\n0.0 0.23 0.0\n0.2 0.4 0.1\n"
BODY_SCHEDULE = "# time vx vy wz\n0.0 0.5 0.1 0.3\n0.2 -0.3 0.2 -0.5\n"
# The velocity task's latency, fixed so that both runs have the same; the runner takes the metadata's.
LATENCY = 2
# Runs the runner with lap-warp, the built-in tasks and robots, and torch made unimportable.
BLOCKED = ("lap_warp", "tasks", "robots", "torch")
LAUNCH = ("import runpy, sys\n"
          f"for name in {BLOCKED!r}: sys.modules[name] = None\n"
          "sys.argv = ['deploy_mujoco', *sys.argv[1:]]\n"
          "runpy.run_path('deploy_mujoco', run_name='__main__')\n")


def _run(*args, cwd=ROOT):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=600,
                          env=env)


def _never_falls(task: str) -> list[str]:
    """--set overrides that keep every world in its first episode: the runner has no
    terminations, so play's rollout is compared while it resets nothing."""
    cfg = get_task(task).make_cfg()
    return [f"terminations.{name}=null" for name in cfg.terminations]  # null removes a term


def _nominal(task: str) -> list[str]:
    """--set overrides that make the velocity task's worlds alike and the runner's: no randomisation
    (a fixed latency instead), no observation noise; in training too (the critic sees the draws)."""
    cfg = get_task(task).make_cfg()
    drawn = [f"events.{name}=null" for name in cfg.events if name not in ("start_state", "latency")]
    if "latency" in cfg.events:
        drawn.append(f"events.latency.params.steps_range=[{LATENCY}, {LATENCY}]")
    quiet = [f"observations.policy.{name}.noise=0" for name, term in cfg.observations.policy.items() if term.noise]
    return drawn + quiet


@pytest.fixture(scope="module", params=TASKS)
def export(request, tmp_path_factory):
    """A one-iteration training with tiny settings, then play.py --engine mujoco with its ONNX file."""
    task = request.param
    base = tmp_path_factory.mktemp(task)
    r = _run("train.py", "--task", task, "--device", "cpu", "--num_envs", "2", "--max_iterations", "1",
             "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[32, 32]", "eval.num_envs=0", *_nominal(task),
             "--log_root", base / "logs")
    assert r.returncode == 0, r.stderr[-3000:]
    out = base / "export"
    extra = []
    if task in ("a1_flat_latent", "a1_velocity"):
        (base / "schedule.txt").write_text(BODY_SCHEDULE if task == "a1_velocity" else SCHEDULE)
        extra = ["--command_schedule", base / "schedule.txt"]
    r = _run("play.py", "--task", task, "--device", "cpu", "--checkpoint", "latest", "--log_root", base / "logs",
             "--num_envs", "2", "--steps", str(STEPS), "--out", out, "--engine", "mujoco", "--mujoco_envs", "2",
             "--mujoco_policy", "onnx", "--no_video", *extra, "--set", *_never_falls(task), *_nominal(task))
    assert r.returncode == 0, r.stderr[-3000:]
    return task, out, extra


def _deploy(export_dir: Path, work: Path, *args):
    """Copy the runner and the export's files alone into ``work`` and run it there."""
    work.mkdir(parents=True, exist_ok=True)
    for name in ("policy.onnx", "scene.xml", "rollout_mujoco.npz"):
        shutil.copy(export_dir / name, work / name)
    shutil.copytree(RUNNER, work / RUNNER.name, ignore=shutil.ignore_patterns("__pycache__"), dirs_exist_ok=True)
    return _run("-c", LAUNCH, *args, cwd=work)


def _metadata(path: Path) -> dict:
    import onnx

    return {p.key: json.loads(p.value) for p in onnx.load(str(path)).metadata_props}


def test_runner_reproduces_play(export, tmp_path):
    task, out, extra = export
    schedule = []
    if extra:
        shutil.copy(extra[1], tmp_path / "schedule.txt")
        schedule = ["--command_schedule", "schedule.txt"]
    r = _deploy(out, tmp_path, ".", "--steps", STEPS, "--start", "rollout_mujoco.npz", "--skip_s", "0.2", *schedule)
    assert r.returncode == 0, r.stderr[-3000:]
    play = np.load(out / "rollout_mujoco.npz")
    mine = np.load(tmp_path / "deploy" / "rollout.npz")
    assert not play["done"].any()  # every world in its first episode
    gear = mujoco.MjModel.from_xml_path(str(out / "scene.xml")).actuator_gear[:, 0]
    keys = ("qpos", "qvel", "obs", "command", "xpos_w", "phase", "command_vel_w", "forward_speed")
    if "raw_action" in play:  # the export's raw action (the velocity task's last_action reads it)
        keys += ("raw_action",)
    for key in keys:
        assert mine[key].shape == play[key].shape, key
        error = float(np.abs(mine[key].astype(np.float64) - play[key]).max())
        assert error <= TOL, f"{task} {key}: {error:.3g}"
    torque_error = np.abs((mine["torque"] - play["torque"]) / gear).max()
    assert torque_error <= TOL, f"{task} torque / gear: {torque_error:.3g}"
    if task == "a1_flat_latent":  # the schedule's second command from 0.2 s on, in both
        assert np.allclose(play["command_vel_w"][25], [0.4, 0.1]) and np.allclose(play["command_vel_w"][0], [0.23, 0])
    if task == "a1_velocity":
        _check_body_command(out, play, mine)
    summary = json.loads((tmp_path / "deploy" / "summary.json").read_text())
    assert summary["steps"] == STEPS and summary["num_envs"] == 2 and summary["mujoco"]["solver"]["iterations"] == 100
    # The velocity figures: the power is |torque x joint velocity| with the state after each step (the next
    # step's recorded qvel), and the tracking compares the commanded components from --skip_s on.
    names = _metadata(out / "policy.onnx")["command_names"]
    v = summary["velocity"]
    if not names:
        assert v is None
        return
    m = mujoco.MjModel.from_xml_path(str(out / "scene.xml"))
    dofs = m.jnt_dofadr[m.actuator_trnid[:, 0]]
    power = np.abs(mine["torque"][:-1] * mine["qvel"][1:][:, :, dofs]).sum(-1)
    np.testing.assert_allclose(mine["power"][:-1], power, rtol=1e-4, atol=1e-4)
    assert v["steps_counted"] == STEPS - 20 and set(v["track_rms"]) == set(names)
    assert v["power_w"] == pytest.approx(float(mine["power"][20:].mean()), rel=1e-5)
    if names == ["vx_w", "vy_w"]:
        np.testing.assert_allclose(mine["base_vel_w"][:-1], mine["qvel"][1:, :, :2], atol=1e-6)
        error = mine["base_vel_w"][20:] - mine["command_vel_w"][20:]
        assert v["track_rms"]["vx_w"] == pytest.approx(float(np.sqrt((error[..., 0] ** 2).mean())), rel=1e-4)


def _slice(meta: dict, function: str) -> slice:
    term = next(t for t in meta["observation_terms"] if t["function"] == function)
    return slice(*term["slice"])


def _check_body_command(out: Path, play: dict, mine: dict) -> None:
    """The velocity task's body-frame command: held from the schedule in both engines and the runner,
    turned into the world frame by the base's yaw; its last_action and its latency as the trainer's."""
    import onnxruntime

    meta = _metadata(out / "policy.onnx")
    first = round(0.2 / meta["control_dt"])  # the schedule's second line
    want = np.array([[0.5, 0.1, 0.3]] * first + [[-0.3, 0.2, -0.5]] * (STEPS - first), dtype=np.float32)
    warp = np.load(out / "rollout.npz")
    for record in (warp, play, mine):
        np.testing.assert_array_equal(record["obs"][..., _slice(meta, "velocity_command")],
                                      np.broadcast_to(want[:, None], (STEPS, 2, 3)))
    np.testing.assert_allclose(mine["command_dir"], play["command_dir"], atol=1e-5)  # the base's yaw
    w, x, y, z = np.moveaxis(play["qpos"][..., 3:7].astype(np.float64), -1, 0)
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    vx, vy = want[:, None, 0], want[:, None, 1]
    np.testing.assert_allclose(play["command_vel_w"], np.stack((np.cos(yaw) * vx - np.sin(yaw) * vy,
                                                                np.sin(yaw) * vx + np.cos(yaw) * vy), -1), atol=1e-5)
    # last_action: zero at the episode's start, then the export's raw action of the step before.
    acted = play["obs"][..., _slice(meta, "last_action")]
    assert not acted[0].any() and acted[1:].any()
    np.testing.assert_array_equal(acted[1:], play["raw_action"][:-1])
    # The trainer's latency: the first command held for LATENCY steps, then each one LATENCY steps late.
    session = onnxruntime.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    sent = np.stack([session.run(["command"], {"obs": play["obs"][t]})[0] for t in range(STEPS)])
    for record in (play, mine):
        np.testing.assert_allclose(record["command"][:LATENCY + 1], np.broadcast_to(sent[0], (LATENCY + 1, *sent[0].shape)),
                                   atol=1e-6)
        np.testing.assert_allclose(record["command"][LATENCY:], sent[:STEPS - LATENCY], atol=1e-6)
    assert not np.allclose(sent[1], sent[0])  # a test that can fail: the commands change


def test_metadata_in_both_files(export):
    task, out, _ = export
    from lap_warp.output.export import read_metadata

    onnx_meta, pt_meta = read_metadata(out / "policy.onnx"), read_metadata(out / "policy.pt")
    assert set(onnx_meta) == set(TABLE_KEYS + CONTEXT_KEYS) and pt_meta == onnx_meta
    record = np.load(out / "rollout.npz")
    assert onnx_meta["joint_names"] == record["joint_names"].tolist() and onnx_meta["task"] == task
    terms = onnx_meta["observation_terms"]
    assert terms[0]["slice"][0] == 0 and terms[-1]["slice"][1] == record["obs"].shape[-1]
    assert all(a["slice"][1] == b["slice"][0] for a, b in zip(terms, terms[1:]))
    model = mujoco.MjModel.from_xml_path(str(out / "scene.xml"))
    assert len(onnx_meta["default_joint_pos"]) == len(onnx_meta["torque_limits"]) == model.nu
    latency = [LATENCY, LATENCY] if task == "a1_velocity" else [0, 0]  # the task's action_latency, as set
    assert onnx_meta["physics_dt"] == model.opt.timestep and onnx_meta["latency_steps"] == latency
    assert onnx_meta["policy_outputs"] == ["command", "action"]
    if task == "a1x2_rod_latent_style":
        assert onnx_meta["command_names"] == [] and onnx_meta["joined_root"] == "rod"
    elif task == "a1_velocity":  # the body_velocity term's names and ranges
        assert onnx_meta["command_names"] == ["vx_b", "vy_b", "wz"] and onnx_meta["joined_root"] is None
        assert onnx_meta["command_ranges"] == [[-1.0, 1.0], [-0.5, 0.5], [-1.0, 1.0]]
    else:
        assert onnx_meta["command_names"] == ["vx_w", "vy_w"] and onnx_meta["joined_root"] is None


def test_rollout_replays_against_the_scene(export):
    """The Warp rollout's states, put into the exported model, give its body positions."""
    _, out, _ = export
    record = np.load(out / "rollout.npz")
    model = mujoco.MjModel.from_xml_path(str(out / "scene.xml"))
    data = mujoco.MjData(model)
    assert record["body_names"].tolist() == [model.body(i).name for i in range(model.nbody)]
    for t in (0, STEPS // 2, STEPS - 1):
        for k in range(record["qpos"].shape[1]):
            data.qpos[:] = record["qpos"][t, k]
            mujoco.mj_kinematics(model, data)
            assert np.abs(data.xpos - record["xpos_w"][t, k]).max() < 1e-5


def test_runner_latency_delays_the_command(export, tmp_path):
    task, out, extra = export
    if task != "a1_flat_latent":
        pytest.skip("one task is enough")
    import onnxruntime

    r = _deploy(out, tmp_path, ".", "--steps", "4", "--start", "rollout_mujoco.npz", "--latency", "2")
    assert r.returncode == 0, r.stderr[-3000:]
    assert "outside the trained range [0, 0]" in r.stdout
    mine = np.load(tmp_path / "deploy" / "rollout.npz")
    session = onnxruntime.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    sent = [session.run(["command"], {"obs": mine["obs"][t]})[0] for t in range(2)]
    # As the trainer's action_latency: the first command held for two steps, then each two steps late.
    for t in range(3):
        np.testing.assert_array_equal(mine["command"][t], sent[0])
    np.testing.assert_array_equal(mine["command"][3], sent[1])
    assert not np.array_equal(sent[0], sent[1])


def _old_export(out: Path, folder: Path) -> Path:
    """``out`` as an export written before the raw action was an output: the command alone, no
    policy_outputs in the metadata."""
    import onnx

    folder.mkdir()
    for name in ("scene.xml", "rollout_mujoco.npz"):
        shutil.copy(out / name, folder / name)
    model = onnx.load(str(out / "policy.onnx"))
    assert [o.name for o in model.graph.output] == ["command", "action"]
    del model.graph.output[1]
    props = {p.key: p.value for p in model.metadata_props if p.key != "policy_outputs"}
    del model.metadata_props[:]
    onnx.helper.set_model_props(model, props)
    onnx.save(model, str(folder / "policy.onnx"))
    return folder


def test_an_old_export_runs_as_before_or_is_refused(export, tmp_path):
    """An export with the command alone: the paper's A1 runs to the same rollout; a policy that reads
    its last action is refused in one line."""
    task, out, extra = export
    if task not in ("a1_flat_latent", "a1_velocity"):
        pytest.skip("one task of each kind is enough")
    old = _old_export(out, tmp_path / "old")
    args = ("--steps", "5", "--start", "rollout_mujoco.npz", "--command_schedule", str(extra[1]))
    r = _deploy(old, tmp_path / "run_old", ".", *args)
    if task == "a1_velocity":
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "no raw action" in r.stderr
        return
    assert r.returncode == 0, r.stderr[-3000:]
    r = _deploy(out, tmp_path / "run_new", ".", *args)
    assert r.returncode == 0, r.stderr[-3000:]
    before, now = (np.load(tmp_path / f / "deploy" / "rollout.npz") for f in ("run_old", "run_new"))
    assert "raw_action" not in before and "raw_action" in now
    for key in ("qpos", "obs", "command", "torque"):
        np.testing.assert_array_equal(before[key], now[key])


def test_play_holds_a_command_on_the_velocity_task(export, tmp_path):
    """play.py --command VX VY on the body-frame task: held in every world, a yaw rate of 0."""
    task, out, _ = export
    if task != "a1_velocity":
        pytest.skip("the body-frame command's task")
    r = _run("play.py", "--task", task, "--device", "cpu", "--log_root", out.parent / "logs", "--num_envs", "2",
             "--steps", "3", "--out", tmp_path / "o", "--no_video", "--command", "0.3", "-0.2", "--set",
             *_nominal(task))
    assert r.returncode == 0, r.stderr[-3000:]
    record = np.load(tmp_path / "o" / "rollout.npz")
    held = record["obs"][..., _slice(_metadata(tmp_path / "o" / "policy.onnx"), "velocity_command")]
    np.testing.assert_array_equal(held, np.broadcast_to(np.float32([0.3, -0.2, 0.0]), held.shape))
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["command_schedule"] == [[0.0, 0.3, -0.2, 0.0]]


def test_play_reports_the_tracking_of_the_velocity_command(export):
    """Each engine's summary has the tracking RMS of the body-frame command, over the steps past the start."""
    from lap_warp.math_utils import quat_rotate_inverse
    from lap_warp.output.rollout import velocity_tracking

    task, out, _ = export
    if task != "a1_velocity":
        pytest.skip("the body-frame command's task")
    held = _slice(_metadata(out / "policy.onnx"), "velocity_command")
    for file, engine in (("rollout.npz", "warp"), ("rollout_mujoco.npz", "mujoco")):
        record = dict(np.load(out / file))
        # The base's velocity: the free joint's world-frame velocity in the base's frame, and its yaw rate.
        qpos, qvel = (torch.from_numpy(record[k]).double() for k in ("qpos", "qvel"))
        lin_b = quat_rotate_inverse(qpos[..., 3:7].reshape(-1, 4), qvel[..., :3].reshape(-1, 3)).reshape(qvel[..., :3].shape)
        vel_b = torch.cat((lin_b[..., :2], qvel[..., 5:6]), -1).numpy()
        np.testing.assert_allclose(record["base_vel_b"], vel_b, atol=1e-5)
        np.testing.assert_array_equal(record["velocity_command_b"], record["obs"][..., held])
        summary = json.loads((out / "summary.json").read_text())[engine]["velocity"]
        assert summary["counted_steps"] == int((record["episode_step"][1:] >= 100).sum())
        tracking = velocity_tracking(record, skip_s=0.1)  # steps 9 to 48 of the 50, both commands of the schedule
        error = (vel_b[1:] - record["velocity_command_b"][:-1])[record["episode_step"][1:] >= 10]
        assert tracking["counted_steps"] == error.shape[0] == 40 * 2
        np.testing.assert_allclose(list(tracking["track_rms"].values()), np.sqrt((error ** 2).mean(0)), rtol=1e-5)


def test_runner_refuses_what_it_does_not_know(export, tmp_path):
    task, out, _ = export
    if task != "a1_flat_latent":
        pytest.skip("one task is enough")
    import onnx

    model = onnx.load(str(out / "policy.onnx"))
    props = {p.key: p.value for p in model.metadata_props}
    terms = json.loads(props["observation_terms"])
    terms[0]["function"] = "randomization_params"  # a trainer term the runner has no sensor for
    props["observation_terms"] = json.dumps(terms)
    del model.metadata_props[:]
    onnx.helper.set_model_props(model, props)
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    onnx.save(model, str(bad / "policy.onnx"))
    r = _deploy(bad, tmp_path / "run1", ".", "--steps", "2")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "randomization_params" in r.stderr
    # A scene other than the one exported with the policy.
    (bad / "scene.xml").write_text((out / "scene.xml").read_text().replace("<worldbody>", "<worldbody>\n", 1))
    shutil.copy(out / "policy.onnx", bad / "policy.onnx")
    r = _deploy(bad, tmp_path / "run2", ".", "--steps", "2")
    assert r.returncode == 2 and "is not the scene" in r.stderr
    r = _deploy(out, tmp_path / "run3", ".", "--steps", "2", "--command", "0.2", "0", "0.5")
    assert r.returncode == 2 and "yaw-rate" in r.stderr


def test_play_refuses_a_command_where_the_task_takes_none(export, tmp_path):
    task, out, _ = export
    if task != "a1x2_rod_latent_style":
        pytest.skip("the rod task reads a target, no velocity")
    logs = out.parent / "logs"
    r = _run("play.py", "--task", task, "--device", "cpu", "--log_root", logs, "--num_envs", "2", "--steps", "2",
             "--out", tmp_path / "o", "--no_video", "--command", "0.3", "0")
    assert r.returncode != 0 and "takes no velocity command" in r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith("error:") and not (tmp_path / "o").exists()


def test_runner_imports_only_numpy_mujoco_onnxruntime():
    """Every module of the runner's folder: those three, Python's own, and its own modules (relative)."""
    allowed = {"numpy", "mujoco", "onnxruntime", "__future__"} | set(sys.stdlib_module_names)
    files = sorted(RUNNER.glob("*.py"))
    assert len(files) > 3 and (RUNNER / "__main__.py") in files
    names = set()
    for path in files:
        tree = ast.parse(path.read_text())
        names |= {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        names |= {n.module.split(".")[0] for n in ast.walk(tree)
                  if isinstance(n, ast.ImportFrom) and n.module and not n.level}
    assert names <= allowed, names - allowed
    assert {"numpy", "mujoco", "onnxruntime"} <= names


def test_schedule_and_command_checks():
    table = parse_schedule("# t vx vy\n0 0.2 0\n1.5 0.4 0.1  # faster\n")
    assert table.tolist() == [[0.0, 0.2, 0.0], [1.5, 0.4, 0.1]]
    for text in ("", "0.5 0.2 0\n", "0 0.2 0\n0 0.3 0\n", "0 0.2\n", "0 a b\n"):
        with pytest.raises(LapWarpError):
            parse_schedule(text)
    names = ["vx_w", "vy_w"]
    assert check_command([0.3, 0.1, 0.0], names, "t") == [0.3, 0.1]
    with pytest.raises(LapWarpError, match="yaw-rate"):
        check_command([0.3, 0.1, 0.5], names, "t")
    with pytest.raises(LapWarpError, match="takes no velocity command"):
        check_command([0.3, 0.1], [], "t")
