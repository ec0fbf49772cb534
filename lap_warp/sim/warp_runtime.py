"""Warp's runtime, started once by whichever part of the library first needs it."""

from __future__ import annotations

import os
import sys
import tempfile

import warp as wp

# What Warp's native start-up prints to stderr where no NVIDIA driver is: on a CPU-only
# machine it tells the user nothing (a CUDA device asked for is refused with its reason).
_NO_DRIVER_LINE = "Could not find or load the NVIDIA CUDA driver"


def init_warp() -> None:
    """Start Warp's runtime once, as its first use would, without the no-driver line."""
    try:
        import warp._src.context as warp_context
    except ImportError:  # older Warp kept it public
        import warp.context as warp_context

    if getattr(warp_context, "runtime", None) is not None:
        return
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as caught:
        os.dup2(caught.fileno(), 2)  # the line comes from C (fprintf), below Python's sys.stderr
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            caught.seek(0)
            rest = [line for line in caught.read().decode(errors="replace").splitlines(keepends=True)
                    if _NO_DRIVER_LINE not in line]
    sys.stderr.write("".join(rest))
