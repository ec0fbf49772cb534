"""play.py ``--viewer native``: the policy acting live in MuJoCo's desktop viewer
(``mujoco.viewer.launch_passive``), steered from the keyboard.

The task steps in MuJoCo Warp as in training; world 0's state is copied into
the viewer's ``MjData`` after each control step, and the loop keeps to real
time where the machine is fast enough. The keys (the viewer's key callback,
GLFW key codes) change the velocity command of a task whose policy reads one
(a command term with ``hold``), within the term's ranges:

  Up / W, Down / S     forward speed vx +/- 0.1 m/s (body frame)
  Left / A, Right / D  lateral speed vy +/- 0.1 m/s
  Q / E                yaw rate wz +/- 0.2 rad/s (Q turns left)
  Space                pause / go on

The viewer needs a display and an OpenGL context of GLFW's: where there is
none (no DISPLAY or WAYLAND_DISPLAY, or the context fails) play.py says why
in one line and exits 2 before it imports the simulation or writes anything.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from lap_warp.errors import LapWarpError

# GLFW's key codes (glfw.KEY_*), as the viewer's key callback gets them.
KEY_RIGHT, KEY_LEFT, KEY_DOWN, KEY_UP, KEY_SPACE = 262, 263, 264, 265, 32
STEP = np.array([0.1, 0.1, 0.2])  # per key press: vx, vy (m/s), wz (rad/s)
# key -> (command index, sign of the change)
KEY_COMMANDS = {
    KEY_UP: (0, 1), ord("W"): (0, 1), KEY_DOWN: (0, -1), ord("S"): (0, -1),
    KEY_LEFT: (1, 1), ord("A"): (1, 1), KEY_RIGHT: (1, -1), ord("D"): (1, -1),
    ord("Q"): (2, 1), ord("E"): (2, -1),
}


def apply_key(key: int, command: np.ndarray, paused: bool, low=None, high=None) -> tuple[np.ndarray, bool]:
    """The command [3] (vx, vy, wz) and the pause flag after pressing ``key`` (a GLFW
    key code), the command kept within [low, high] where given; other keys change nothing."""
    command = np.array(command, dtype=float)
    if key == KEY_SPACE:
        return command, not paused
    if key in KEY_COMMANDS:
        index, sign = KEY_COMMANDS[key]
        command[index] = round(command[index] + sign * STEP[index], 6)  # no drift from repeated sums
        if low is not None and high is not None:
            command = np.clip(command, low, high)
    return command, paused


# A hidden GLFW window with a current context, as the viewer makes; GLFW's errors raised (by
# default the Python binding only warns, and mujoco.GLContext then "succeeds" without a window).
_GLFW_PROBE = """
import sys, glfw
glfw.ERROR_REPORTING = "raise"
glfw.init()
glfw.window_hint(glfw.VISIBLE, 0)
window = glfw.create_window(16, 16, "probe", None, None)
if not window:
    sys.exit("GLFW made no window")
glfw.make_context_current(window)
glfw.terminate()
"""


def probe_glfw(env: dict, timeout: float = 30.0) -> str:
    """Why GLFW cannot open a window with an OpenGL context, tried in a child process; '' if it can."""
    try:
        r = subprocess.run([sys.executable, "-c", _GLFW_PROBE], env=env, capture_output=True, text=True,
                           timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"no window within {timeout:.0f} s"
    if r.returncode == 0:
        return ""
    lines = [line.strip() for line in r.stderr.splitlines() if line.strip()]
    return lines[-1] if lines else f"exit code {r.returncode}"


def display_problem(env=None, probe=probe_glfw) -> str:
    """Why no desktop viewer can open here ('' if one can): no display named, or no
    OpenGL context of GLFW's on it (``probe(env)``, a child process)."""
    env = os.environ if env is None else env
    if not env.get("DISPLAY") and not env.get("WAYLAND_DISPLAY"):
        return ("no display (DISPLAY and WAYLAND_DISPLAY are unset): the native viewer needs a desktop; "
                "headless, play.py without --viewer films the policy")
    reason = probe(dict(env))
    if reason:
        where = env.get("WAYLAND_DISPLAY") or env.get("DISPLAY")
        return f"no OpenGL context on display {where!r} ({reason})"
    return ""


class Controls:
    """The viewer's keyboard state, changed from the viewer's thread."""

    def __init__(self, low=None, high=None):
        self.low, self.high = low, high
        self.command = np.zeros(3) if low is None else np.clip(np.zeros(3), low, high)
        self.paused = False
        self.changed = True  # the command is to be given to the task
        self._lock = threading.Lock()

    def on_key(self, key: int) -> None:
        with self._lock:
            command, self.paused = apply_key(key, self.command, self.paused, self.low, self.high)
            if not np.array_equal(command, self.command):
                self.command, self.changed = command, True
                print(f"[lap-warp] command vx {command[0]:+.2f} m/s, vy {command[1]:+.2f} m/s, "
                      f"wz {command[2]:+.2f} rad/s", flush=True)

    def take_command(self):
        """The command if it changed since the last call, else None."""
        with self._lock:
            if not self.changed:
                return None
            self.changed = False
            return self.command.copy()


def play_native(args, task_name: str, task_class: type, cfg, device: str, notices=()) -> None:
    """Run the checkpoint's policy in the desktop viewer until its window closes."""
    import mujoco
    import mujoco.viewer
    import torch

    from lap_warp.learn.rl import apply_run_networks, check_checkpoint_task, find_checkpoint, load_runner
    from lap_warp.learn.velocity_eval import held_command_term

    notices = list(notices)
    checkpoint = find_checkpoint(args.checkpoint, Path(args.log_root), task_name, notify=notices.append)
    check_checkpoint_task(checkpoint, task_name)
    apply_run_networks(cfg, checkpoint, args.set)
    for notice in notices:
        print(notice)
    task, runner = load_runner(task_class, cfg, device, checkpoint, task_name)
    task.set_training_progress(1.0)
    policy = runner.get_inference_policy(device)
    term = held_command_term(task)
    controls = Controls(*(t.cpu().numpy() for t in (term.low, term.high))) if term is not None else Controls()
    keys = "arrows / WASD, Q / E: the command; " if term is not None else ""
    print(f"[lap-warp] viewer: {task_name}, world 0 of {task.num_envs}, {checkpoint}; {keys}space: pause")
    mjm = task.sim.mjm
    data = mujoco.MjData(mjm)
    obs = task.get_observations()
    with mujoco.viewer.launch_passive(mjm, data, key_callback=controls.on_key) as viewer:
        while viewer.is_running():
            started = time.monotonic()
            if not controls.paused:
                command = controls.take_command()
                if command is not None and term is not None:
                    term.hold(command)
                    obs = task.compute_observations()
                with torch.no_grad():
                    obs, _, _, _ = task.step(policy(obs))
                data.qpos[:] = task.sim.qpos[0].cpu().numpy()
                mujoco.mj_forward(mjm, data)
            viewer.sync()
            time.sleep(max(0.0, task.control_dt - (time.monotonic() - started)))


def check_display() -> None:
    """One line, before anything heavy is imported or written, where no viewer can open."""
    reason = display_problem()
    if reason:
        raise LapWarpError(f"--viewer native: {reason}")
