"""play.py end to end on the CPU: export, rollout record, video, classic MuJoCo, errors."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
from conftest import actor_network

from lap_warp.errors import LapWarpError
from lap_warp.prior.demos import model_checksum

ROOT = Path(__file__).resolve().parent.parent
TASK = "a1_flat_latent"
ENVS, STEPS, VIDEO_WORLDS = 2, 40, 2
EPISODE = 30  # control steps: every world's first episode ends within the rollout
FPS = 50  # every 2nd step of the 100 Hz control
W, H = 160, 120


def _run(script, *args, cwd):
    env = os.environ | {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([sys.executable, str(ROOT / script), *args], capture_output=True, text=True, cwd=cwd,
                          timeout=600, env=env)


@pytest.fixture(scope="module")
def log_root(tmp_path_factory):
    """A run of one PPO iteration with small networks (its config.yaml names the sizes)."""
    root = tmp_path_factory.mktemp("logs")
    r = _run("train.py", "--task", TASK, "--device", "cpu", "--num_envs", "2", "--max_iterations", "1",
             "--set", "runner.num_steps_per_env=4", "runner.hidden_dims=[32, 32]", "eval.num_envs=0",
             "--log_root", str(root), cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    return root


@pytest.fixture(scope="module")
def checkpoint(log_root):
    return next((log_root / TASK).iterdir()) / "model_0.pt"


@pytest.fixture(scope="module")
def played(log_root, tmp_path_factory):
    out = tmp_path_factory.mktemp("play") / "out"
    r = _run("play.py", "--task", TASK, "--device", "cpu", "--checkpoint", "latest", "--log_root", str(log_root),
             "--num_envs", str(ENVS), "--steps", str(STEPS), "--out", str(out), "--engine", "mujoco",
             "--video_fps", str(FPS), "--video_worlds", str(VIDEO_WORLDS), "--video_size", str(W), str(H),
             # A converged solver, so that the two engines' steps can be compared (below): with fewer
             # iterations each engine stops at its own unconverged answer.
             "--set", "sim.iterations=10", "sim.ls_iterations=20", f"env.episode_length={EPISODE}", cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def _play_module():
    spec = importlib.util.spec_from_file_location("play_cli", ROOT / "play.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_file_written(played):
    from lap_warp.output.rollout import OUTPUT_FILES

    assert sorted(p.name for p in played.iterdir()) == sorted(OUTPUT_FILES)  # and no temporary file left
    for name in OUTPUT_FILES:
        assert (played / name).stat().st_size > 0, name


def test_overwrite_removes_the_earlier_export_only(tmp_path):
    from lap_warp.output.rollout import prepare_out_dir

    out = tmp_path / "export"
    out.mkdir()
    (out / "rollout_mujoco.npz").write_text("from an earlier --engine mujoco run")
    (out / "notes.txt").write_text("the user's")
    prepare_out_dir(out, overwrite=True)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_record_keys_and_shapes(played):
    rec = np.load(played / "rollout.npz")
    mjm = mujoco.MjModel.from_xml_path(str(ROOT / "robots/a1/a1.xml"))
    J = mjm.nu
    shapes = {
        "time": (STEPS, ENVS), "qpos": (STEPS, ENVS, mjm.nq), "qvel": (STEPS, ENVS, mjm.nv),
        "xpos_w": (STEPS, ENVS, mjm.nbody, 3), "command": (STEPS, ENVS, J), "torque": (STEPS, ENVS, J),
        "reward": (STEPS, ENVS), "reward_task": (STEPS, ENVS), "reward_style": (STEPS, ENVS),
        "done": (STEPS, ENVS), "time_out": (STEPS, ENVS), "terminated": (STEPS, ENVS),
        "forward_speed": (STEPS, ENVS), "joint_names": (J,), "foot_force": (STEPS, ENVS, 4), "foot_names": (4,),
    }
    for key, shape in shapes.items():
        assert rec[key].shape == shape, key
    assert rec["raw_action"].shape[:2] == (STEPS, ENVS) and rec["raw_action"].shape[2] > J  # latent + residual
    assert rec["done"].dtype == bool
    assert str(rec["model_sha256"]) == model_checksum(ROOT / "robots/a1/a1.xml")
    gear = mjm.actuator_gear[:, 0]
    np.testing.assert_allclose(rec["torque"], np.clip(rec["command"], -1, 1) * gear, rtol=1e-6, atol=1e-5)
    assert json.loads(str(rec["metadata"]))["task"] == TASK


def test_video_decodes(played):
    import imageio.v2 as imageio

    with imageio.get_reader(str(played / "rollout.mp4"), format="FFMPEG") as reader:
        frames = [frame for frame in reader]  # list() would trust the reader's infinite length hint
    assert len(frames) == STEPS // 2
    assert frames[0].shape == (H, W * VIDEO_WORLDS, 3)
    assert frames[0].std() > 5  # not a blank image


def test_exported_policies_reproduce_the_recorded_commands(played):
    import onnxruntime

    rec = np.load(played / "rollout.npz")
    obs = rec["obs"].reshape(-1, rec["obs"].shape[-1])
    want = rec["command"].reshape(obs.shape[0], -1)
    session = onnxruntime.InferenceSession(str(played / "policy.onnx"), providers=["CPUExecutionProvider"])
    onnx_out = session.run(["command"], {"obs": obs})[0]
    jit_out = torch.jit.load(str(played / "policy.pt"))(torch.from_numpy(obs)).numpy()
    np.testing.assert_allclose(onnx_out, jit_out, atol=1e-5)
    np.testing.assert_allclose(jit_out, want, atol=1e-5)
    assert np.abs(jit_out).max() <= 1.0


def test_replayed_qpos_gives_the_recorded_body_positions(played):
    rec = np.load(played / "rollout.npz")
    mjm = mujoco.MjModel.from_xml_path(str(ROOT / "robots/a1/a1.xml"))
    assert str(rec["model_sha256"]) == model_checksum(ROOT / "robots/a1/a1.xml")
    data = mujoco.MjData(mjm)
    for t in range(0, STEPS, 7):
        for n in range(ENVS):
            data.qpos[:] = rec["qpos"][t, n]
            mujoco.mj_forward(mjm, data)
            np.testing.assert_allclose(data.xpos, rec["xpos_w"][t, n], atol=1e-4)


def test_recorded_transitions_replay_in_classic_mujoco(played):
    """(qpos_t, qvel_t, command_t) stepped by classic MuJoCo gives qpos_{t+1}:
    the record is aligned, and the Warp physics agree with the C engine (in most
    steps to float32 round-off; contact-rich steps differ more)."""
    rec = np.load(played / "rollout.npz")
    mjm = mujoco.MjModel.from_xml_path(str(ROOT / "robots/a1/a1.xml"))
    data = mujoco.MjData(mjm)
    decimation = round(float(rec["control_dt"]) / mjm.opt.timestep)
    errors = []
    for t in range(STEPS - 1):
        for n in np.flatnonzero(~rec["done"][t]):
            mujoco.mj_resetData(mjm, data)
            data.qpos[:], data.qvel[:], data.ctrl[:] = rec["qpos"][t, n], rec["qvel"][t, n], rec["command"][t, n]
            for _ in range(decimation):
                mujoco.mj_step(mjm, data)
            errors.append(np.abs(data.qpos - rec["qpos"][t + 1, n]).max())
    assert len(errors) > STEPS and np.median(errors) < 1e-5


def test_classic_engine_is_driven_by_the_export(played):
    summary = json.loads((played / "summary.json").read_text())
    assert summary["task"] == TASK and summary["engine"] == "mujoco" and summary["steps"] == STEPS
    for engine in ("warp", "mujoco"):
        s = summary[engine]
        for key in ("task_reward_per_step", "style_reward_per_step", "forward_speed_mean", "falls",
                    "episode_lengths", "episode_length_mean_with_running"):
            assert key in s, (engine, key)
        assert 0.0 <= s["task_reward_per_step"] <= 1.0 and 0.0 <= s["style_reward_per_step"] <= 1.0
    assert summary["export_check"]["onnx_max_abs_error"] <= 1e-5
    # Each engine names its solver: Warp the one set for this run, classic MuJoCo its own converged defaults.
    assert (summary["warp"]["solver"]["iterations"], summary["warp"]["solver"]["ls_iterations"]) == (10, 20)
    assert (summary["mujoco"]["solver"]["iterations"], summary["mujoco"]["solver"]["ls_iterations"]) == (100, 50)
    assert summary["mujoco"]["mujoco_warnings"] == {}  # a stable rollout raises none
    rec = np.load(played / "rollout_mujoco.npz")
    assert rec["qpos"].shape[:2] == (STEPS, 2)
    net = torch.jit.load(str(played / "policy.pt"))
    np.testing.assert_allclose(net(torch.from_numpy(rec["obs"][5])).numpy(), rec["command"][5], atol=1e-6)
    # The export's raw action beside it: what the task took as the policy's (last_action, the action rate).
    command, action = net.command_and_action(torch.from_numpy(rec["obs"][5]))
    np.testing.assert_allclose(command.numpy(), rec["command"][5], atol=1e-6)
    np.testing.assert_allclose(action.numpy(), rec["raw_action"][5], atol=1e-6)
    # Not a copy of the Warp rollout: its own physics, its own start states.
    assert np.all(np.isfinite(rec["qpos"]))


def _fails(argv, capsys, message):
    play = _play_module()
    with pytest.raises(LapWarpError, match=message):
        play.main(argv)
    with pytest.raises(SystemExit) as e:
        from lap_warp.cli_args import run_main

        run_main(lambda: play.main(argv))
    captured = capsys.readouterr()
    assert e.value.code == 2 and "error:" in captured.err
    return captured.out


def test_checkpoint_of_another_task_is_refused(checkpoint, tmp_path, capsys):
    state = torch.load(checkpoint, weights_only=False)
    state["infos"]["task"] = "a1_flat"
    foreign = tmp_path / "model_7.pt"
    torch.save(state, foreign)
    out = tmp_path / "out"
    _fails(["--task", TASK, "--device", "cpu", "--checkpoint", str(foreign), "--out", str(out)], capsys,
           "is from task 'a1_flat'")
    assert not out.exists()


def test_missing_checkpoint_is_refused(tmp_path, capsys):
    printed = _fails(["--task", TASK, "--device", "cpu", "--checkpoint", str(tmp_path / "nope.pt"),
                      "--out", str(tmp_path / "o")], capsys, "checkpoint not found")
    assert printed == "", printed  # not even the CPU's world-count notice before the error
    _fails(["--task", TASK, "--device", "cpu", "--log_root", str(tmp_path), "--out", str(tmp_path / "o")],
           capsys, "no runs with checkpoints")


def test_output_folder_is_not_overwritten(checkpoint, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("keep me")
    _fails(["--task", TASK, "--device", "cpu", "--checkpoint", str(checkpoint), "--out", str(out)], capsys,
           "not empty; pass --overwrite")
    assert (out / "summary.json").read_text() == "keep me" and len(list(out.iterdir())) == 1
    a_file = tmp_path / "file"
    a_file.write_text("x")
    _fails(["--task", TASK, "--device", "cpu", "--checkpoint", str(checkpoint), "--out", str(a_file)], capsys,
           "is a file")


def test_arguments_and_out_are_checked_before_the_checkpoint(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    missing = str(tmp_path / "nope.pt")
    _fails(["--task", TASK, "--device", "cpu", "--checkpoint", missing, "--out", str(a_file)], capsys, "is a file")
    _fails(["--task", TASK, "--device", "cpu", "--checkpoint", missing, "--steps", "0"], capsys, "--steps must be")
    _fails(["--task", TASK, "--device", "cpu", "--checkpoint", missing, "--mujoco_iterations", "0"], capsys,
           "--mujoco_iterations must be")


@pytest.fixture()
def read_only_dir(tmp_path):
    """A folder no file can be made in, even by root: immutable where the file
    system allows it, else a folder of /sys."""
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o555)
    if os.geteuid() == 0:
        made = subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode == 0
        if not made:
            folder.chmod(0o755)
            folder = Path("/sys/lap_warp_test_out")
    yield folder
    subprocess.run(["chattr", "-i", str(folder)], capture_output=True)
    if folder.is_relative_to(tmp_path):
        folder.chmod(0o755)


def test_a_read_only_out_is_one_line(checkpoint, read_only_dir, capsys):
    for out in (read_only_dir, read_only_dir / "export"):
        _fails(["--task", TASK, "--device", "cpu", "--checkpoint", str(checkpoint), "--out", str(out)], capsys,
               "is not writable")


def test_without_gl_the_video_is_skipped_and_the_rest_written(log_root, tmp_path):
    out = tmp_path / "out"
    env = _without_egl(tmp_path) | {"MUJOCO_GL": "egl"}
    r = subprocess.run([sys.executable, str(ROOT / "play.py"), "--task", TASK, "--device", "cpu", "--checkpoint",
                        "latest", "--log_root", str(log_root), "--num_envs", "1", "--steps", "4", "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT, timeout=600, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    skipped = [line for line in r.stdout.splitlines() if "video skipped" in line]
    assert len(skipped) == 1 and "MUJOCO_GL=egl" in skipped[0] and "libegl1" in skipped[0], r.stdout[-2000:]
    assert sorted(p.name for p in out.iterdir()) == ["policy.onnx", "policy.pt", "rollout.npz", "scene.xml", "summary.json"]
    assert "MUJOCO_GL=egl" in json.loads((out / "summary.json").read_text())["warp"]["video"]["skipped"]


def _without_egl(folder: Path) -> dict:
    """An environment in which no EGL library can be found or loaded (as on a
    GPU server without one): a sitecustomize that hides it from ctypes."""
    site = folder / "no_egl"
    site.mkdir()
    (site / "sitecustomize.py").write_text(
        "import ctypes, ctypes.util\n"
        "_find, _init = ctypes.util.find_library, ctypes.CDLL.__init__\n"
        "ctypes.util.find_library = lambda name: None if 'EGL' in name else _find(name)\n"
        "def _cdll(self, name, *args, **kwargs):\n"
        "    if name and 'EGL' in str(name):\n"
        "        raise OSError(f'{name}: cannot open shared object file')\n"
        "    _init(self, name, *args, **kwargs)\n"
        "ctypes.CDLL.__init__ = _cdll\n"
    )
    return os.environ | {"PYTHONPATH": os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")]))}


def test_gl_probe_names_why_a_backend_cannot_load(tmp_path):
    from lap_warp.output.render import probe_gl_backend

    assert probe_gl_backend("egl") == ""  # this machine renders (the video test above)
    no_egl = probe_gl_backend("egl", _without_egl(tmp_path))
    assert no_egl.startswith("MUJOCO_GL=egl: ") and "EGL" in no_egl[len("MUJOCO_GL=egl: "):]
    assert "invalid value" in probe_gl_backend("bogus")  # this one fails inside `import mujoco`


@pytest.mark.parametrize("backend", ["egl", "bogus"])
def test_an_unloadable_backend_is_switched_off_before_mujoco_is_imported(backend, tmp_path):
    code = ("from lap_warp.output.render import choose_gl_backend\n"
            "choice = choose_gl_backend()\n"
            "import os, mujoco\n"
            "print(choice.backend, os.environ['MUJOCO_GL'], '|', choice.reason)\n")
    env = _without_egl(tmp_path) | {"MUJOCO_GL": backend}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.startswith(f"None disable | MUJOCO_GL={backend}: "), r.stdout


def test_grid_frame():
    from lap_warp.output.render import grid_frame

    tiles = [np.full((4, 6, 3), i, dtype=np.uint8) for i in range(3)]
    grid = grid_frame(tiles)
    assert grid.shape == (8, 12, 3) and grid[4:, 6:].max() == 0 and grid[4:, :6].min() == 2


def test_export_check_rejects_a_difference():
    from lap_warp.output.export import _check

    a = torch.zeros(3, 12)
    assert _check("policy.pt", a, a) == 0.0
    with pytest.raises(LapWarpError, match="differs from the torch pipeline"):
        _check("policy.pt", a + 1e-3, a)
    with pytest.raises(LapWarpError, match="differs"):
        _check("policy.onnx", a * float("nan"), a)


@pytest.mark.parametrize("action", ["torque", "latent", "position"])
def test_export_folds_normaliser_actor_and_action_term(action, tmp_path):
    """Both action terms, a trained-looking normaliser; no simulation needed."""
    from types import SimpleNamespace

    from tensordict import TensorDict

    from lap_warp.mdp.actions import LatentPriorAction, PositionAction, TorqueAction
    from lap_warp.output.export import export_policy, load_onnx, load_torchscript
    from lap_warp.prior.autoencoder import ActionAutoencoder

    torch.manual_seed(0)
    mjm = mujoco.MjModel.from_xml_path(str(ROOT / "robots/a1/a1.xml"))
    J, latent, obs_dim = mjm.nu, 6, 37
    if action == "torque":
        term = TorqueAction(J)
    elif action == "position":
        term = PositionAction(torch.tensor(mjm.key_qpos[0, 7:], dtype=torch.float32) / 4, 0.5)
    else:
        term = LatentPriorAction(ActionAutoencoder(J, latent).decoder, latent, J, 0.3)
    obs = TensorDict({"policy": torch.randn(3, obs_dim)}, batch_size=[3])
    policy = actor_network(obs, term.raw_dim, hidden=(16, 16))
    policy.obs_normalizer._mean.uniform_(-1, 1)
    policy.obs_normalizer._std.uniform_(0.1, 2)
    policy.eval()
    task = SimpleNamespace(sim=SimpleNamespace(mjm=mjm), action_term=term, device=torch.device("cpu"),
                           get_observations=lambda: obs)
    report = export_policy(policy, task, tmp_path)
    assert report["torchscript_max_abs_error"] <= 1e-5 and report["onnx_max_abs_error"] <= 1e-5
    x = torch.randn(50, obs_dim) * 3
    with torch.no_grad():
        want = term(policy(TensorDict({"policy": x}, batch_size=[50]))).clamp(-1, 1)
    np.testing.assert_allclose(load_torchscript(tmp_path / "policy.pt")(x).numpy(), want.numpy(), atol=1e-5)
    np.testing.assert_allclose(load_onnx(tmp_path / "policy.onnx")(x).numpy(), want.numpy(), atol=1e-5)


def test_summary_scores_each_worlds_first_episode(played):
    """The paper's metric in the summary, recomputed by hand from rollout.npz."""
    rec = np.load(played / "rollout.npz")
    got = json.loads((played / "summary.json").read_text())["warp"]["first_episodes"]
    returns, falls, lengths = [], 0, []
    causes = np.zeros(len(rec["fall_term_names"]))
    for n in range(rec["done"].shape[1]):
        ends = np.flatnonzero(rec["done"][:, n])
        if not len(ends):
            continue
        end = ends[0]
        returns.append(rec["reward_task"][: end + 1, n].sum())
        lengths.append(end + 1)
        fell = bool(rec["terminated"][end, n] and not rec["nonfinite"][end, n])
        falls += fell
        causes += fell * rec["fall_terms"][end, n]
    assert got["episodes"] == len(returns) == ENVS and got["running"] == 0
    assert got["task_return"] == pytest.approx(np.mean(returns), rel=1e-5)
    assert got["fall_share"] == pytest.approx(falls / len(returns))
    assert list(got["fall_causes"]) == rec["fall_term_names"].tolist()
    assert list(got["fall_causes"].values()) == pytest.approx(list(causes / len(returns)))
    assert got["episode_length"] == pytest.approx(np.mean(lengths))


def test_the_trained_run_is_marked_finished_and_latest_says_which(log_root, played):
    run = next((log_root / TASK).iterdir())
    assert json.loads((run / "finished.json").read_text()) == {"checkpoint": "model_0.pt"}
    assert (played / "summary.json").is_file()


def test_a_failed_export_leaves_no_part_of_itself(checkpoint, tmp_path, capsys, monkeypatch):
    """A failure after the policy files are written (here in the rollout) removes them: a
    folder of policy files without summary.json would pass for an export."""
    from lap_warp.output import playback

    def broken_rollout(*args, **kwargs):
        raise LapWarpError("the rollout broke")

    monkeypatch.setattr(playback, "record_warp", broken_rollout)
    out = tmp_path / "new"
    printed = _fails(["--task", TASK, "--device", "cpu", "--checkpoint", str(checkpoint), "--num_envs", "2",
                      "--steps", "5", "--out", str(out)], capsys, "the rollout broke")
    assert "wrote" in printed and "policy.pt" in printed  # it got as far as the policy files
    assert not out.exists()
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "notes.txt").write_text("mine")
    (kept / "summary.json").write_text("an earlier export's")
    _fails(["--task", TASK, "--device", "cpu", "--checkpoint", str(checkpoint), "--num_envs", "2", "--steps", "5",
            "--out", str(kept), "--overwrite"], capsys, "the rollout broke")
    assert sorted(p.name for p in kept.iterdir()) == ["notes.txt"]
