"""The CUDA MPS daemon for the grid's side-by-side jobs.

Without it, the processes of several small runs share the GPU by time slices,
and a 512-world run is bound by kernel launch latency, so the card idles
between their kernels. Under one MPS control daemon their kernels run
concurrently (docs/benchmarks.md has the measured gain). The daemon here is
private to the grid: its pipe and log folders are fresh ones, named to the
job processes through the environment, and it is quit when the grid ends or
is stopped.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from lap_warp.errors import LapWarpError

CONTROL = "nvidia-cuda-mps-control"
MODES = ("auto", "on", "off")


def available() -> bool:
    return shutil.which(CONTROL) is not None


def wanted(mode: str, on_gpu: bool, capacity: int) -> bool:
    """Whether to run the grid under the daemon: ``on`` requires it (a one-line error where it cannot
    be had), ``auto`` takes it on a GPU with jobs side by side when the control program exists."""
    if mode == "off":
        return False
    if mode == "on":
        if not on_gpu:
            raise LapWarpError("--mps on needs a CUDA device: the grid runs on the CPU here")
        if not available():
            raise LapWarpError(f"--mps on: {CONTROL} is not on PATH (it comes with the NVIDIA driver)")
        return True
    return on_gpu and capacity > 1 and available()


class Daemon:
    """A private MPS control daemon: ``start`` sets the environment the job processes inherit,
    ``stop`` quits the daemon and restores it. Use as a context manager."""

    VARIABLES = ("CUDA_MPS_PIPE_DIRECTORY", "CUDA_MPS_LOG_DIRECTORY")

    def __init__(self):
        self.root: Path | None = None
        self._saved: dict[str, str | None] = {}

    def start(self) -> None:
        # A short path under the temp folder: the pipe folder holds Unix sockets, whose paths are short.
        self.root = Path(tempfile.mkdtemp(prefix="lap_warp_mps_"))
        env = {"CUDA_MPS_PIPE_DIRECTORY": str(self.root / "pipe"), "CUDA_MPS_LOG_DIRECTORY": str(self.root / "log")}
        for path in env.values():
            Path(path).mkdir()
        self._saved = {k: os.environ.get(k) for k in self.VARIABLES}
        os.environ.update(env)
        result = subprocess.run([CONTROL, "-d"], capture_output=True, text=True)
        if result.returncode != 0:
            self._restore()
            message = (result.stderr or result.stdout).strip().splitlines()
            raise LapWarpError(f"the MPS daemon did not start ({CONTROL} -d exited {result.returncode}"
                               + (f": {message[-1]}" if message else "") + "); pass --mps off to run without it")

    def stop(self) -> None:
        if self.root is None:
            return
        try:  # in a finally clause: a daemon that does not answer must not hide the error being raised
            subprocess.run([CONTROL], input="quit\n", capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired) as e:
            print(f"[reproduce] the MPS daemon did not quit ({e}); it stops with the machine")
        self._restore()
        shutil.rmtree(self.root, ignore_errors=True)
        self.root = None

    def _restore(self) -> None:
        for k, v in self._saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v

    def __enter__(self) -> "Daemon":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
