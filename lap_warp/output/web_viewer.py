"""``play.py --viewer web``: a page (viser) that shows the policy acting live and steers it.

The simulation is ``lap_warp.output.live.LiveSim``; this module draws it and feeds it
the page's controls. Every frame it takes the control steps due, then moves the drawn
bodies to the worlds' poses (``sim.xpos_w``, ``sim.xquat_w``): the first
``MAX_DRAWN_WORLDS`` worlds, side by side on flat ground (where the model has a height
field, where the task put them). The scene moves, not the camera: with "follow" on, the
selected world's base stays in the middle of the view wherever the camera is put.

The page: the bodies' geoms (``lap_warp.output.model_meshes``), the floor or the terrain,
the command as an arrow (orange; the base's velocity in blue); sliders for the forward,
lateral and yaw-rate command, in the ranges the task was trained on, which hold it in every
world; the keyboard (viser's hotkeys): W / S or up / down forward, A / D or left / right
lateral, Q / E yaw, X zero, space pause; buttons to pause, take one step, reset and give
the worlds back their drawn commands; a speed factor and a world selector; uPlot plots of
the selected world's reward terms (weight x value, per step) and of its episode's task
return; a line with the step, the real-time factor, the frame rate and the checkpoint.
"""

from __future__ import annotations

import contextlib
import io
import math
import signal
import threading
import time
from collections import deque

import numpy as np

from lap_warp.errors import LapWarpError

# The simulation's modules (torch, mujoco) load inside the functions: play.py checks the
# viewer's arguments, viser among them, before they do.

EXTRA = "viewer"  # the optional dependencies of pyproject.toml that hold viser
DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8080
MAX_DRAWN_WORLDS = 16
WORLD_SPACING = 1.5  # m between drawn worlds on flat ground
FRAME_RATE = 30.0  # frames a second the page is sent, at most
READOUT_EVERY_S = 0.25  # the text and the plots change this often
ARROW_HEIGHT = 0.25  # m above the base
CAMERA_POSITION, CAMERA_LOOK_AT = (1.6, -1.6, 0.9), (0.0, 0.0, 0.25)  # m, about a followed A1's base
COMMAND_RGB, VELOCITY_RGB = (255, 140, 0), (40, 110, 255)
# Key -> (command index, direction): one press moves the command by KEY_STEP of that index.
KEYS = {"W": (0, 1), "arrowup": (0, 1), "S": (0, -1), "arrowdown": (0, -1),
        "A": (1, 1), "arrowleft": (1, 1), "D": (1, -1), "arrowright": (1, -1),
        "Q": (2, 1), "E": (2, -1)}
KEY_STEP = (0.1, 0.1, 0.2)  # m/s, m/s, rad/s
SLIDER_LABELS = ("forward (m/s)", "lateral (m/s)", "yaw rate (rad/s)")
# viser's camera also moves on W A S D Q E and the arrows: in the page, these keys are taken
# before the camera sees them and sent on without their key code, which the camera reads
# and viser's hotkeys (matched by key) do not need. An image that fails to load runs it:
# viser's HTML element is set as innerHTML, where a <script> would not run.
_KEY_JS = """if (!window.lapWarpKeys) { window.lapWarpKeys = true;
const codes = new Set(['KeyW','KeyA','KeyS','KeyD','KeyQ','KeyE','ArrowUp','ArrowDown','ArrowLeft','ArrowRight']);
for (const type of ['keydown', 'keyup']) window.addEventListener(type, (e) => {
  const t = e.target;
  if (!e.isTrusted || !codes.has(e.code) || (t && ['INPUT','TEXTAREA','SELECT'].includes(t.tagName))) return;
  e.stopImmediatePropagation(); e.preventDefault();
  document.documentElement.dispatchEvent(new KeyboardEvent(type, {key: e.key, bubbles: true, cancelable: true}));
}, true); }"""
KEY_SCRIPT = f'<img src="data:," alt="" style="display:none" onerror="{_KEY_JS.replace(chr(34), "&quot;")}">'
PALETTE = ("#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#46f0f0", "#f032e6", "#bcf60c", "#008080",
           "#9a6324", "#800000", "#808000", "#000075", "#808080")


def require_viser() -> None:
    """A one-line error, naming the extra, where viser is not installed."""
    try:
        import viser  # noqa: F401
    except ImportError:
        raise LapWarpError(f"--viewer web needs viser, the '{EXTRA}' extra: pip install -e '.[{EXTRA}]'") from None


class WebViewer:
    """The page of a ``lap_warp.output.live.LiveSim``, served on ``host``:``port`` (a port in use: the next free one)."""

    def __init__(self, live, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, title: str = "lap-warp",
                 policy_line=lambda: "", frame_rate: float = FRAME_RATE):
        require_viser()
        import viser

        self.live, self.host, self.policy_line, self.period = live, host, policy_line, 1.0 / frame_rate
        task = live.task
        self.worlds = list(range(min(task.num_envs, MAX_DRAWN_WORLDS)))
        self.offsets = self._world_offsets(task.sim.mjm)  # [W, 3]
        with contextlib.redirect_stdout(io.StringIO()):  # viser's own banner: serve() prints the address
            self.server = viser.ViserServer(host=host, port=port, label=title, verbose=False)
        # No share button: it would open a tunnel through viser's servers, past the bound address.
        self.server.gui.configure_theme(show_share_button=False)
        self.server.scene.set_up_direction("+z")
        self.frames = 0
        self._frame_times: deque[float] = deque(maxlen=64)
        self._readout_at = 0.0
        self._drawn = None  # the state last drawn
        self._build_scene()
        self._build_gui()
        self.draw()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.server.get_port()}"

    def _world_offsets(self, mjm) -> np.ndarray:
        from lap_warp.output.model_meshes import has_height_field

        count = len(self.worlds)
        if has_height_field(mjm):  # the task places its worlds on the terrain
            return np.zeros((count, 3))
        cols = math.ceil(math.sqrt(count))
        return np.array([[WORLD_SPACING * (i // cols), WORLD_SPACING * (i % cols), 0.0] for i in range(count)])

    # --------------------------------------------------------------- scene
    def _build_scene(self) -> None:
        from lap_warp.output.model_meshes import body_meshes, static_shapes

        scene, mjm = self.server.scene, self.live.task.sim.mjm
        self.server.initial_camera.position = CAMERA_POSITION
        self.server.initial_camera.look_at = CAMERA_LOOK_AT
        self.root = scene.add_frame("/scene", show_axes=False)  # moved so that the followed world stays in view
        meshes, planes = static_shapes(mjm)
        self.static = [scene.add_mesh_simple(f"/scene/static_{i}", v, f, color=rgb, opacity=o if o < 1 else None,
                                             flat_shading=True)
                       for i, (v, f, rgb, o) in enumerate(meshes)]
        self.floors = [scene.add_grid(f"/scene/floor_{i}", width=p.size[0], height=p.size[1], plane_color=(236, 236, 236),
                                      plane_opacity=1.0, cell_color=(205, 205, 205), section_color=(160, 160, 160),
                                      cell_size=0.5, section_size=1.0, position=p.pos, wxyz=p.quat)
                       for i, p in enumerate(planes)]
        self.plane_poses = [np.array(p.pos) for p in planes]
        count = len(self.worlds)
        self.bodies = []
        for i, m in enumerate(body_meshes(mjm)):
            handle = scene.add_batched_meshes_simple(
                f"/scene/body_{m.body}_{i}", m.vertices, m.faces, batched_wxyzs=np.tile([1.0, 0, 0, 0], (count, 1)),
                batched_positions=np.zeros((count, 3)), batched_colors=m.rgb, opacity=m.opacity if m.opacity < 1 else None,
                lod="off")
            self.bodies.append((m.body, handle))
        zero = np.zeros((count, 2, 3))
        zero[:, 1, 0] = 1e-3  # an arrow needs a direction
        self.command_arrows = scene.add_arrows("/scene/command", zero, COMMAND_RGB, shaft_radius=0.012,
                                               head_radius=0.03, head_length=0.06)
        self.velocity_arrows = scene.add_arrows("/scene/velocity", zero, VELOCITY_RGB, shaft_radius=0.008,
                                                head_radius=0.02, head_length=0.04)

    def set_robots_visible(self, visible: bool) -> None:
        for _, handle in self.bodies:
            handle.visible = visible
        self._drawn = None

    # ----------------------------------------------------------------- gui
    def _build_gui(self) -> None:
        from lap_warp.output.live import COMMAND_NAMES

        gui, live = self.server.gui, self.live
        gui.add_html(KEY_SCRIPT)
        self.status = gui.add_markdown("")
        self.sliders = []
        with gui.add_folder("Command"):
            if live.steerable:
                held = live.held_command or [0.0, 0.0, 0.0]
                for label, (low, high), value in zip(SLIDER_LABELS, live.command_ranges(), held):
                    slider = gui.add_slider(label, min=low, max=high, step=0.05, initial_value=float(np.clip(value, low, high)),
                                            disabled=low == high)
                    slider.on_update(lambda _: self._command_from_sliders())
                    self.sliders.append(slider)
                gui.add_button("Stop (zero command)").on_click(lambda _: self.zero_command())
                gui.add_button("Task's own commands").on_click(lambda _: live.release_command())
                gui.add_markdown("Keys: W / S or up / down forward, A / D or left / right lateral, Q / E yaw, "
                                 "X zero, space pause.")
                for key, (index, sign) in KEYS.items():
                    gui.add_command(f"command {COMMAND_NAMES[index]} {'+' if sign > 0 else '-'} ({key})",
                                    hotkey=key).on_trigger(lambda _, i=index, s=sign: self.nudge(i, s))
                gui.add_command("zero command (X)", hotkey="X").on_trigger(lambda _: self.zero_command())
            else:
                gui.add_markdown("This task's policy reads no body-frame velocity command: its worlds follow "
                                 "their own commands.")
        with gui.add_folder("Simulation"):
            self.pause_button = gui.add_button("Pause")
            self.pause_button.on_click(lambda _: self.toggle_pause())
            gui.add_command("pause / resume (space)", hotkey="space").on_trigger(lambda _: self.toggle_pause())
            gui.add_button("Step").on_click(lambda _: self.single_step())
            gui.add_button("Reset").on_click(lambda _: live.request_reset())
            self.speed = gui.add_slider("speed", min=0.1, max=4.0, step=0.1, initial_value=live.speed)
            self.speed.on_update(lambda _: live.set_speed(self.speed.value))
            self.world_select = gui.add_dropdown("world", tuple(str(w) for w in self.worlds), initial_value="0")
            self.world_select.on_update(lambda _: live.select_world(int(self.world_select.value)))
            self.follow = gui.add_checkbox("follow the world", initial_value=True)
        with gui.add_folder("Plots"):
            series = ({"label": "time (s)"},) + tuple(
                {"label": name, "stroke": PALETTE[i % len(PALETTE)], "width": 1.5} for i, name in enumerate(live.terms))
            empty = tuple(np.zeros(1) for _ in series)
            self.term_plot = gui.add_uplot(empty, series, title="reward terms: weight x value, per step", aspect=1.4)
            self.return_plot = gui.add_uplot(
                (np.zeros(1), np.zeros(1)),
                ({"label": "episode time (s)"}, {"label": "task return", "stroke": "#1f5eea", "width": 2}),
                title="this episode's task return", aspect=1.4)

    def _command_from_sliders(self) -> None:
        self.live.set_command(*(s.value for s in self.sliders))

    def nudge(self, index: int, sign: int) -> None:
        """A key press: the command's ``index`` moves by its step, within the slider's range."""
        slider = self.sliders[index]
        value = float(np.clip(slider.value + sign * KEY_STEP[index], slider.min, slider.max))
        if value == slider.value and self.live.held_command is None:
            self._command_from_sliders()  # the first key after the task's own commands holds the sliders'
        slider.value = round(value, 6)  # the slider's callback holds the command

    def zero_command(self) -> None:
        for slider in self.sliders:
            slider.value = float(np.clip(0.0, slider.min, slider.max))
        self._command_from_sliders()

    def toggle_pause(self) -> None:
        paused = self.live.toggle_pause()
        self.pause_button.label = "Resume" if paused else "Pause"

    def single_step(self) -> None:
        self.live.pause(True)
        self.pause_button.label = "Resume"
        self.live.request_step(1)

    # ---------------------------------------------------------------- draw
    def draw(self) -> None:
        """Move the drawn bodies to the worlds' poses now, and the text and plots every READOUT_EVERY_S."""
        live = self.live
        now = time.monotonic()
        self.frames += 1
        self._frame_times.append(now)
        if now - self._readout_at >= READOUT_EVERY_S:
            self._readout_at = now
            self._readout()
        drawn = (live.version, live.world, self.follow.value)
        if drawn == self._drawn:  # nothing moved (paused): the page keeps its frame
            return
        self._drawn = drawn
        xpos, xquat = live.poses(self.worlds)  # [W, nbody, 3], [W, nbody, 4]
        xpos = xpos + self.offsets[:, None, :]
        selected = self.worlds.index(live.world) if live.world in self.worlds else 0
        base_body = live.task.robot.base.body_id
        base = xpos[selected, base_body]
        shift = np.array([base[0], base[1], 0.0]) if self.follow.value else np.zeros(3)
        commanded, actual = live.planar_velocities(self.worlds)
        with self.server.atomic():
            self.root.position = -shift
            for floor, pos in zip(self.floors, self.plane_poses):  # the grid goes along in whole sections
                floor.position = pos + np.array([round(shift[0]), round(shift[1]), 0.0])
            for body, handle in self.bodies:
                handle.batched_positions = xpos[:, body]
                handle.batched_wxyzs = xquat[:, body]
            self.command_arrows.points = _arrows(xpos[:, base_body], commanded)
            self.velocity_arrows.points = _arrows(xpos[:, base_body], actual)

    @property
    def up_to_date(self) -> bool:
        """The page was sent the worlds' state as it is now."""
        return self._drawn is not None and self._drawn[0] == self.live.version

    def frame_rate(self) -> float:
        """Frames drawn per second, over the recent frames."""
        t = self._frame_times
        return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0

    def _readout(self) -> None:
        live, w = self.live, self.live.world
        line = (f"**step** {live.steps} · **sim** {live.sim_time:.2f} s · **real-time factor** "
                f"{live.real_time_factor():.2f} · **frames** {self.frame_rate():.1f}/s"
                + (" · **paused**" if live.paused else ""))
        held = "held" if live.held_command is not None else "the task's own"
        command = (f"command ({', '.join(f'{v:.2f}' for v in live.command_now()[w])}) {held} · "
                   if live.steerable else "")
        ret, last = float(live.task_return[w]), float(live.last_return[w])
        world = (f"**world {w}**: {command}episode "
                 f"{int(live.task.episode_steps[w]) * live.control_dt:.1f} s, task return {ret:.1f}"
                 + ("" if math.isnan(last) else f" (last episode {last:.1f})"))
        policy = self.policy_line()
        self.status.content = "  \n".join(x for x in (line, world, policy, *list(live.messages)[-1:]) if x)
        time_s, terms, episode_s, returns = live.plot_data()
        if len(time_s) > 1:
            self.term_plot.data = (time_s, *terms.T)
        if len(episode_s) > 1:
            self.return_plot.data = (episode_s, returns)

    # ----------------------------------------------------------------- run
    def run(self, stop: threading.Event | None = None, announce: str | None = None) -> None:
        """Step and draw at the frame rate until ``stop`` is set or, in the main thread, Ctrl-C
        (SIGINT); then close the server. ``announce`` is printed once Ctrl-C is taken, so a
        Ctrl-C on reading it stops the viewer as one later would."""
        stop = stop or threading.Event()
        # Ctrl-C ends the loop between two frames rather than inside a step; a second one at once.
        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGINT, lambda *_: (stop.set(), signal.signal(signal.SIGINT, previous)))
        try:
            if announce:
                print(announce, flush=True)
            while not stop.is_set():
                started = time.monotonic()
                self.live.tick(budget_s=self.period)
                self.draw()
                stop.wait(max(0.0, self.period - (time.monotonic() - started)))
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
            self.server.stop()


def _arrows(base: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """[W, 2, 3] arrows from above each base along a planar velocity (1 m per m/s)."""
    start = base + np.array([0.0, 0.0, ARROW_HEIGHT])
    v = np.concatenate((velocity, np.zeros((len(velocity), 1))), -1)
    short = np.linalg.norm(v, axis=-1) < 1e-3
    v[short] = [1e-3, 0.0, 0.0]  # an arrow needs a direction
    return np.stack((start, start + v), 1)


# ----------------------------------------------------------------- play.py
def check_viewer_args(args) -> None:
    """What ``--viewer web`` needs that no task tells: viser, a port, and no flag of the export's
    that it would not honour."""
    require_viser()
    if not 0 <= args.port <= 65535:
        raise LapWarpError(f"--port must be in 0 to 65535 (0: any free port), got {args.port}")
    if args.engine != "warp" or args.command_schedule is not None:
        raise LapWarpError("--viewer web runs MuJoCo Warp with the page's controls: drop --engine mujoco and "
                           "--command_schedule (--command sets the command it starts with)")


def serve(args, task_name: str, task_class: type, cfg, device: str, notices=()) -> None:
    """``play.py --viewer web``: load the checkpoint, serve the page until Ctrl-C. ``latest`` is the
    newest run, finished or not, and a run folder (``latest`` too) is followed: each newer
    checkpoint that training writes there is loaded."""
    from pathlib import Path

    from lap_warp.learn.rl import apply_run_networks, check_checkpoint_task, find_checkpoint, load_runner
    from lap_warp.output.live import CheckpointPolicy, LiveSim

    notices = list(notices)
    checkpoint = find_checkpoint(args.checkpoint, Path(args.log_root), task_name, notify=notices.append)
    check_checkpoint_task(checkpoint, task_name)
    follow = checkpoint.parent if args.checkpoint == "latest" or Path(args.checkpoint).is_dir() else None
    apply_run_networks(cfg, checkpoint, args.set)
    for notice in notices:
        print(notice)
    followed = f", following {follow} for newer checkpoints" if follow is not None else ""
    print(f"[lap-warp] viewer of {task_name}: {cfg.env.num_envs} worlds on {device}, {checkpoint}{followed}",
          flush=True)
    task, runner = load_runner(task_class, cfg, device, checkpoint, task_name)
    task.set_training_progress(1.0)  # the policy as deployed
    policy = CheckpointPolicy(runner, device, checkpoint, follow)
    live = LiveSim(task, policy)
    if args.command is not None:
        if not live.steerable:
            raise LapWarpError(f"task {task_name} has no body-frame velocity command (vx, vy, wz) to start with: "
                               "drop --command")
        values = [float(v) for v in args.command]
        if len(values) not in (2, 3):
            raise LapWarpError(f"--command is VX VY [WZ] (body frame, m/s and rad/s), got {values}")
        live.set_command(*(values + [0.0])[:3])

    def policy_line() -> str:
        line = f"**policy** {policy.checkpoint.name}"
        if policy.iteration >= 0:
            line += f" (iteration {policy.iteration}" + (", following the run)" if follow is not None else ")")
        return line + (f" · {policy.error}" if policy.error else "")

    viewer = WebViewer(live, args.host, args.port, title=f"lap-warp: {task_name}", policy_line=policy_line)
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"[lap-warp] viewer: bound to {args.host}: whoever reaches this machine's port "
              f"{viewer.server.get_port()} can watch and steer", flush=True)
    taken = f" (port {args.port} was taken)" if args.port and viewer.server.get_port() != args.port else ""
    viewer.run(announce=f"[lap-warp] viewer at {viewer.url}{taken} (Ctrl-C stops it)")
    print("[lap-warp] viewer stopped", flush=True)
