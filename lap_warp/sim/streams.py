"""One CUDA stream for torch and Warp.

Torch's legacy default stream cannot be captured into a CUDA graph, and two
streams would need host syncs or events between every torch op and Warp
launch. So on a CUDA device torch is switched onto Warp's (non-default)
stream: graphs, kernels and torch ops are then ordered without host syncs.
"""

from __future__ import annotations

import torch
import warp as wp

from lap_warp.sim.warp_runtime import init_warp


def use_warp_stream(device: str) -> None:
    """Make Warp's stream of ``device`` torch's current stream (no-op on the CPU)."""
    init_warp()
    wp_device = wp.get_device(device)
    if not wp_device.is_cuda:
        return
    stream = wp.get_stream(wp_device)
    current = torch.cuda.current_stream(wp_device.ordinal)
    if current.cuda_stream != stream.cuda_stream:
        torch.cuda.set_stream(torch.cuda.ExternalStream(stream.cuda_stream, device=torch.device(device)))
