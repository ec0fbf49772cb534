"""play.py --viewer web: the live loop without a browser, the geoms' meshes, and the page in
Debian's chromium (Playwright drives it through its executable_path; never ``playwright
install``). One browser and one served page for the module's browser tests.

Where chromium, playwright or viser is missing these tests skip with the reason, except
under CI=true, where they fail: CI installs them (.ci/run)."""

from __future__ import annotations

import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import make_task

from lap_warp.errors import LapWarpError

ROOT = Path(__file__).resolve().parent.parent
TASK = "a1_velocity"
CHROMIUM_FLAGS = ["--no-sandbox", "--enable-unsafe-swiftshader", "--use-gl=angle", "--use-angle=swiftshader",
                  # this machine's closed network refuses Chromium's own connections
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def missing(reason: str):
    """Skip outside CI; under CI a missing piece is a failure, never a skip."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI=true and {reason}")
    pytest.skip(reason)


def need_viser():
    try:
        import viser  # noqa: F401
    except ImportError:
        missing("viser is not installed (pip install -e '.[viewer]')")


def chromium_path() -> str:
    path = os.environ.get("LAP_WARP_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if not path:
        missing("no chromium here (Debian: apt-get install chromium)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing("playwright is not installed (pip install -e '.[test]')")
    return path


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def make_runner(task):
    """A runner of the task's own networks, untrained, as play.py's load_runner builds one."""
    from lap_warp.config import to_dict
    from lap_warp.learn.rl import RslRlVecEnv, Runner, runner_dict

    runner = Runner(RslRlVecEnv(task, to_dict(task.cfg)), runner_dict(task.cfg.runner), log_dir=None, device="cpu")
    runner.task_name = TASK
    return runner


@pytest.fixture(scope="module")
def two_worlds():
    task = make_task(TASK, 2)
    task.set_training_progress(1.0)
    return task, make_runner(task)


# ------------------------------------------------------------ the loop
def test_the_loop_keeps_the_clock_and_obeys_pause_step_and_speed(two_worlds):
    from lap_warp.output.live import LiveSim

    task, runner = two_worlds
    clock = FakeClock()
    live = LiveSim(task, runner.get_inference_policy("cpu"), clock=clock, max_steps=10)
    clock.t += 0.05
    assert live.tick() == 5 and math.isclose(live.sim_time, 0.05)
    live.set_speed(2.0)
    clock.t += 0.025
    assert live.tick() == 5
    live.pause()
    clock.t += 1.0
    assert live.tick() == 0 and math.isclose(live.sim_time, 0.1)
    live.request_step(2)
    assert live.tick() == 2 and live.steps == 12
    live.pause(False)
    live.set_speed(1.0)
    clock.t += 1.0  # far behind: ten steps, and the rest is dropped, not caught up later
    assert live.tick() == 10
    clock.t += 0.01
    assert live.tick() == 1
    with pytest.raises(LapWarpError, match="speed"):
        live.set_speed(0.0)


def test_a_pause_during_a_tick_holds_from_the_next_step(two_worlds):
    from lap_warp.output.live import LiveSim

    task, runner = two_worlds
    policy, calls = runner.get_inference_policy("cpu"), []

    def pausing_policy(obs):  # the viewer's thread pauses while the loop is in its second step
        calls.append(1)
        if len(calls) == 2:
            live.pause()
        return policy(obs)

    clock = FakeClock()
    live = LiveSim(task, pausing_policy, clock=clock, max_steps=10)
    clock.t += 0.05  # five steps due
    assert live.tick() == 2 and live.steps == 2
    clock.t += 0.05
    assert live.tick() == 0
    live.request_step(1)
    assert live.tick() == 1 and live.steps == 3


def test_a_held_command_reaches_the_policy_and_the_task_return_sums_the_task_term(two_worlds):
    from lap_warp.output.live import LiveSim

    task, runner = two_worlds
    clock = FakeClock()
    live = LiveSim(task, runner.get_inference_policy("cpu"), clock=clock)
    assert live.steerable and live.command_ranges() == [(-1.0, 1.0), (-0.5, 0.5), (-1.0, 1.0)]
    live.set_command(0.4, -0.2, 0.3)
    live.pause()
    live.tick()  # a command takes effect at a tick, paused or not
    held = np.array([0.4, -0.2, 0.3], dtype=np.float32)
    assert np.allclose(live.command_now(), held)
    command = task.obs_policy.slices()["command"]
    assert np.allclose(live.policy_obs()[command].numpy(), held)  # the observation the policy acts on next
    live.pause(False)
    for _ in range(6):
        clock.t += 0.03
        live.tick()
    assert np.allclose(live.command_now(), held)  # across the resets of any world that fell
    # The running episode's task return is the task term's episode sum, world by world.
    assert torch.allclose(live.task_return, task.rewards.episode_sums["task"], atol=1e-4)
    time_s, terms, episode_s, returns = live.plot_data()
    assert terms.shape == (live.steps, len(live.terms)) and np.allclose(np.diff(time_s), task.control_dt)
    assert len(returns) == 0 or math.isclose(returns[-1], float(live.task_return[0]), rel_tol=1e-5, abs_tol=1e-5)
    weights = np.array([task.rewards.weights.get(n, 0.0) for n in live.terms])
    last = np.array([float(task.rewards.last_values[n][0]) for n in live.terms])
    assert np.allclose(terms[-1], weights * last)  # weight x value, the last step of world 0
    live.release_command()
    live.tick()
    assert not np.allclose(live.command_now(), held)  # the worlds draw their own again
    live.select_world(1)
    assert len(live.history) == 0
    with pytest.raises(LapWarpError, match="world 2"):
        live.select_world(2)
    live.request_reset()
    live.pause()
    live.tick()
    assert int(task.episode_steps.max()) == 0 and float(live.task_return.abs().max()) == 0.0


def test_the_checkpoint_policy_follows_the_run_folder(two_worlds, tmp_path):
    from lap_warp.output.live import CheckpointPolicy

    task, runner = two_worlds
    run = tmp_path / "run"
    runner.save(str(run / "model_0.pt"))
    clock = FakeClock()
    policy = CheckpointPolicy(runner, "cpu", run / "model_0.pt", follow=run, poll_s=2.0, clock=clock)
    obs = task.get_observations()
    before = policy(obs).clone()
    assert policy.poll() is None  # nothing newer
    state = torch.load(run / "model_0.pt", weights_only=False)
    for key, value in state["actor_state_dict"].items():
        if value.is_floating_point():
            state["actor_state_dict"][key] = value * 1.5
    torch.save(state, run / "model_7.pt")
    assert policy.poll() is None  # not yet: it looks every poll_s
    clock.t += 2.0
    assert "model_7.pt (iteration 7)" in policy.poll() and policy.iteration == 7
    assert not torch.allclose(policy(obs), before)
    (run / "model_9.pt").write_bytes(b"not a checkpoint")  # a file that does not load is passed over
    clock.t += 2.0
    assert "kept model_7.pt" in policy.poll() and policy.iteration == 7
    clock.t += 2.0
    assert policy.poll() is None  # said once
    runner.load_checkpoint(run / "model_0.pt")  # the module's runner as it was


# ------------------------------------------------------------ geometry
def test_the_bodies_meshes_hold_every_drawn_geom_in_the_body_frame(two_worlds):
    need_viser()
    import mujoco

    from lap_warp.output.model_meshes import body_meshes, static_shapes

    mjm = two_worlds[0].sim.mjm
    meshes = body_meshes(mjm)
    trunk = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    assert {m.body for m in meshes} == {int(b) for b in set(mjm.geom_bodyid) if b != 0}
    box = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, "trunk")
    blue = next(m for m in meshes if m.body == trunk and m.rgb == tuple(round(255 * c) for c in mjm.geom_rgba[box][:3]))
    half = mjm.geom_size[box]
    inside = np.all(np.abs(blue.vertices - mjm.geom_pos[box]) <= half + 1e-6, axis=1)
    assert inside.sum() >= 8  # the box's corners, among the cylinders beside it
    foot = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, "FR_foot")
    calf = next(m for m in meshes if m.body == int(mjm.geom_bodyid[foot]) and m.rgb == (230, 128, 26))
    centre = mjm.geom_pos[foot]
    assert np.allclose(np.linalg.norm(calf.vertices - centre, axis=1), mjm.geom_size[foot][0], atol=1e-6)
    _, planes = static_shapes(mjm)
    assert len(planes) == 1 and planes[0].size == (40.0, 40.0)


def test_the_height_field_mesh_is_the_terrain_surface():
    need_viser()
    import mujoco

    from lap_warp.output.model_meshes import hfield_mesh, static_shapes
    from lap_warp.sim.terrain import TerrainCfg, add_terrain, generate

    terrain = generate(TerrainCfg(rows=2, cols=3, types=("rough", "stairs_up", "gaps"), cell_size=2.0, border=0.5,
                                  platform=0.8, step_width=0.2, rough_height=(0.1, 0.2), rough_grid=0.1, seed=3))
    spec = mujoco.MjSpec()
    geom = add_terrain(spec, terrain)
    mjm = spec.compile()
    meshes, planes = static_shapes(mjm)  # drawn though its group is the height scan's, not a visible one
    assert len(meshes) == 1 and not planes
    for limit in (10**7, 2000):  # every sample, then every k-th
        vertices, faces = hfield_mesh(mjm, mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, geom.name), limit)
        assert len(vertices) <= max(limit, 4 * math.sqrt(limit) + 4) or limit > 10**6
        heights = np.array([terrain.height_at(x, y) for x, y in vertices[:, :2]])
        assert np.abs(vertices[:, 2] - heights).max() < 1e-5
        assert faces.max() == len(vertices) - 1
    assert len(hfield_mesh(mjm, 0, 10**7)[0]) == terrain.heights.size


# ----------------------------------------------------------- play.py
def test_a_missing_viser_is_one_line_naming_the_extra(monkeypatch):
    import importlib.util

    spec = importlib.util.spec_from_file_location("play_cli", ROOT / "play.py")
    play = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(play)
    monkeypatch.setitem(sys.modules, "viser", None)  # import viser raises ImportError
    with pytest.raises(LapWarpError, match=r"'viewer' extra: pip install -e '\.\[viewer\]'"):
        play.main(["--task", TASK, "--viewer", "web"])
    monkeypatch.undo()
    need_viser()
    with pytest.raises(LapWarpError, match="drop --engine mujoco"):
        play.main(["--task", TASK, "--viewer", "web", "--engine", "mujoco"])


def test_play_serves_the_page_until_ctrl_c(two_worlds, tmp_path):
    need_viser()
    log_root = tmp_path / "logs"
    two_worlds[1].save(str(log_root / TASK / "run" / "model_0.pt"))
    proc = subprocess.Popen([sys.executable, str(ROOT / "play.py"), "--task", TASK, "--viewer", "web", "--port", "0",
                             "--device", "cpu", "--num_envs", "1", "--log_root", str(log_root), "--command", "0.3", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path)
    lines = []
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            found = re.search(r"viewer at (http://127\.0\.0\.1:\d+)", line)
            if found:
                page = urllib.request.urlopen(found.group(1), timeout=30).read().decode()
                assert "<html" in page
                break
        else:
            pytest.fail("no address printed in 240 s")
        assert found, "".join(lines)[-3000:]
        assert any("following" in line and "run" in line for line in lines)  # 'latest' follows its run
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and "viewer stopped" in out, "".join(lines) + out


# ------------------------------------------------------------ the page
class Served:
    """One A1 world under a served page, in chromium: the module's browser session."""

    def __init__(self, page, live, viewer):
        self.page, self.live, self.viewer = page, live, viewer

    def wait(self, condition, timeout_s: float = 20.0, what: str = "") -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out waiting for {what} (held command {self.live.held_command}, "
                            f"sliders {[sl.value for sl in self.viewer.sliders]})")
            time.sleep(0.05)

    def pause(self) -> None:
        """Pause, and wait for a tick to end after it: no step of the viewer's thread under way."""
        self.live.pause()
        ticks = self.live.ticks
        self.wait(lambda: self.live.ticks > ticks, what="a tick after the pause")

    def quiet_controls(self, quiet_s: float = 1.0, timeout_s: float = 20.0) -> None:
        """Wait until the held command has not changed for ``quiet_s``: a loaded machine's browser
        can send a dragged slider's last values late, after the next test's keys."""
        deadline = time.monotonic() + timeout_s
        last, since = self.live.held_command, time.monotonic()
        while time.monotonic() - since < quiet_s:
            if time.monotonic() > deadline:
                pytest.fail(f"the held command kept changing for {timeout_s} s")
            time.sleep(0.05)
            now = self.live.held_command
            if now != last:
                last, since = now, time.monotonic()

    def canvas_shot(self) -> np.ndarray:
        """The 3D view (the GUI panel left out) once two shots in a row agree: the page has
        finished fading its nodes in and drawing the last frame sent."""
        import imageio.v2 as imageio

        box = self.page.locator("canvas").first.bounding_box()
        clip = {"x": box["x"], "y": box["y"], "width": box["width"] * 0.6, "height": box["height"]}
        last = None
        for _ in range(60):
            shot = imageio.imread(self.page.screenshot(clip=clip)).astype(np.int16)
            if last is not None and np.abs(shot - last).max() <= 2:
                return shot
            last = shot
            time.sleep(0.5)
        pytest.fail("the view did not settle in 30 s")


@pytest.fixture(scope="module")
def served():
    need_viser()
    executable = chromium_path()
    from playwright.sync_api import sync_playwright

    from lap_warp.output.live import LiveSim
    from lap_warp.output.web_viewer import WebViewer

    task = make_task(TASK, 1)
    task.set_training_progress(1.0)
    live = LiveSim(task, make_runner(task).get_inference_policy("cpu"))
    viewer = WebViewer(live, port=0)
    stop = threading.Event()
    thread = threading.Thread(target=viewer.run, args=(stop,), daemon=True)
    thread.start()
    started = time.monotonic()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=executable, headless=True, args=CHROMIUM_FLAGS)
        try:
            page = browser.new_page(viewport={"width": 960, "height": 600})
            page.goto(viewer.url)
            served = Served(page, live, viewer)
            served.wait(lambda: page.evaluate("window.lapWarpKeys === true"), 60, "the page's key script")
            for close in page.locator(".mantine-Notification-closeButton").all():  # software WebGL's notice
                close.click()
            print(f"\n[web viewer] chromium up and the page loaded in {time.monotonic() - started:.1f} s")
            yield served
        finally:
            browser.close()
            stop.set()
            thread.join(10)


def test_the_page_loads_and_connects(served):
    assert len(served.viewer.server.get_clients()) == 1
    assert served.page.get_by_text("forward (m/s)").count() == 1
    served.wait(lambda: "real-time factor" in served.page.inner_text("body"), what="the status line")


def test_a_screenshot_shows_the_robot(served):
    live = served.live
    served.pause()
    version = live.version
    live.request_reset()  # the start state: the untrained policy's robot in a pose of its own
    served.wait(lambda: live.version > version and served.viewer.up_to_date, what="the reset drawn")
    # A loaded machine's browser can still be drawing frames sent before the pause when the
    # view looks settled: the robot's shots before and after the empty one must agree.
    for _ in range(5):
        with_robot = served.canvas_shot()
        served.viewer.set_robots_visible(False)
        try:
            empty = served.canvas_shot()
        finally:
            served.viewer.set_robots_visible(True)
        again = served.canvas_shot()
        if (np.abs(again - with_robot).sum(-1) > 40).sum() < 50:
            break
    else:
        pytest.fail("the view with the robot changed while paused, five times")
    changed = np.abs(with_robot - empty).sum(-1) > 40
    h, w = changed.shape
    middle = int(served.page.locator("canvas").first.bounding_box()["width"] / 2)  # of the view, not of the shot
    central = changed[int(0.2 * h):int(0.8 * h), middle - int(0.2 * w):middle + int(0.2 * w)].sum()
    print(f"\n[web viewer] the robot covers {changed.sum()} pixels of the {w} x {h} view, {central} of them "
          "in its middle")
    # The A1 at its start state covers some 2,100 to 3,000 of these pixels, by its drawn heading.
    assert changed.sum() > 1000
    assert central > 0.9 * changed.sum()  # in the middle of the view, where the followed base is drawn
    assert np.median(with_robot[changed].sum(-1)) < np.median(empty[changed].sum(-1))  # darker than the floor


def test_the_forward_slider_sets_the_command_the_simulation_reads(served):
    live, page = served.live, served.page
    live.pause()
    thumb = page.get_by_role("slider").first.bounding_box()  # forward's, in [-1, 1], at 0
    track = page.locator(".mantine-Slider-root").first.bounding_box()
    y = thumb["y"] + thumb["height"] / 2
    page.mouse.move(thumb["x"] + thumb["width"] / 2, y)
    page.mouse.down()
    page.mouse.move(track["x"] + 0.8 * track["width"], y, steps=5)
    page.mouse.up()
    served.wait(lambda: live.held_command is not None and live.held_command[0] > 0.3, what="the slider's command")
    served.quiet_controls()  # the drag's last value arrived
    value = live.held_command[0]
    served.wait(lambda: math.isclose(live.command_now()[0, 0], value, abs_tol=1e-6), what="the command held")
    command = live.task.obs_policy.slices()["command"]
    assert math.isclose(float(live.policy_obs()[command][0]), value, abs_tol=1e-6)


def test_keys_set_the_command(served):
    live, page = served.live, served.page
    live.pause()
    served.quiet_controls()
    page.mouse.click(200, 400)  # the 3D view has the focus
    page.keyboard.press("x")
    served.wait(lambda: np.allclose(live.command_now()[0], 0.0), what="X: zero")
    page.keyboard.press("w")
    page.keyboard.press("ArrowUp")
    page.keyboard.press("q")
    page.keyboard.press("ArrowLeft")
    served.wait(lambda: np.allclose(live.command_now()[0], [0.2, 0.1, 0.2], atol=1e-6),
                what="W, up, Q and left: (0.2, 0.1, 0.2)")


def test_pause_stops_the_clock(served):
    live, page = served.live, served.page
    live.pause(False)
    served.wait(lambda: live.steps > 0, what="steps")
    page.mouse.click(200, 400)
    page.keyboard.press(" ")
    served.wait(lambda: live.paused, what="space: pause")
    ticks = live.ticks
    served.wait(lambda: live.ticks > ticks, what="a tick after the pause")  # a step under way when it came ends
    steps, sim_time = live.steps, live.sim_time
    time.sleep(1.0)
    assert live.steps == steps and live.sim_time == sim_time
    page.get_by_role("button", name="Step").click()
    served.wait(lambda: live.steps == steps + 1, what="one step")
    page.get_by_role("button", name="Resume").click()
    served.wait(lambda: live.steps > steps + 10, what="steps after resuming")


def test_frame_rate_and_real_time_factor_of_one_a1_world(served):
    live, viewer = served.live, served.viewer
    live.pause(False)
    live.set_speed(1.0)
    time.sleep(1.0)
    wall, sim, frames = time.monotonic(), live.sim_time, viewer.frames
    time.sleep(5.0)
    span = time.monotonic() - wall
    rtf, fps = (live.sim_time - sim) / span, (viewer.frames - frames) / span
    # What the machine can do: steps of this world alone, the page still served.
    served.pause()
    started = time.monotonic()
    with torch.no_grad():
        for _ in range(100):
            live._step()
    alone = 100 * live.control_dt / (time.monotonic() - started)
    print(f"\n[web viewer] one A1 world on the CPU: {fps:.1f} frames/s sent (at most {1 / viewer.period:.0f}), "
          f"real-time factor {rtf:.2f} at speed 1; stepping alone {alone:.2f} x real time "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    assert fps > 2.0
    # Paced to the clock: real time where the machine can step faster, and never faster than asked.
    assert rtf <= 1.1 and rtf >= min(0.8, 0.6 * alone)
