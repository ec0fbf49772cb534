"""Stopping a run cleanly on SIGINT (Ctrl-C) or SIGTERM (a scheduler, torchrun).

The first signal asks the run to stop when its iteration ends, so it can save
a checkpoint of a finished update; a second Ctrl-C stops it at once. SIGTERM
never stops it at once: torchrun passes it on to every rank right after the
terminal's SIGINT, and a scheduler that will not wait sends SIGKILL.
"""

from __future__ import annotations

import signal
import sys
import threading

import torch

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class GracefulStop:
    """While entered, SIGINT and SIGTERM set ``signum`` instead of ending the
    process (main thread only: Python delivers signals there)."""

    def __init__(self):
        self.signum = 0
        self._previous: dict[int, object] = {}

    def __enter__(self) -> GracefulStop:
        if threading.current_thread() is threading.main_thread():
            for s in SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame) -> None:
        name = signal.Signals(signum).name
        if self.signum and signum == signal.SIGINT:
            raise KeyboardInterrupt  # the second Ctrl-C: abandon the iteration
        if not self.signum:
            self.signum = signum
            again = "; Ctrl-C again to stop at once, unsaved" if signum == signal.SIGINT else ""
            print(f"\n[lap-warp] {name}: stopping after this iteration, with a checkpoint{again}",
                  file=sys.stderr, flush=True)

    def agreed(self, distributed: bool = False, device: str | torch.device = "cpu") -> int:
        """The signal to stop on, 0 for none. Over several ranks, the largest
        any rank received (one small all-reduce): every rank stops at the same
        iteration, or the others would wait for it in the next update."""
        if not distributed:
            return self.signum
        flag = torch.tensor([self.signum], dtype=torch.int32, device=device)
        torch.distributed.all_reduce(flag, op=torch.distributed.ReduceOp.MAX)
        return int(flag.item())
