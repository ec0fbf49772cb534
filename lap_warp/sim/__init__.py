"""Simulation: the batched MuJoCo Warp worlds (``core``), the sizes its worlds need (``capacity``), views of the robots
and bodies in them (``robot``), scenes built from several robot models
(``scene``), and the stream torch and Warp share (``streams``)."""

import warp as wp

# Kernel compilation is reported once by the front ends, not per module.
wp.config.quiet = True
if hasattr(wp, "LOG_WARNING"):
    wp.config.log_level = wp.LOG_WARNING

from lap_warp.sim.capacity import contact_bound  # noqa: F401,E402
from lap_warp.sim.core import Sim, SimCfg, WarpPhysics  # noqa: F401,E402
from lap_warp.sim.warp_runtime import init_warp  # noqa: F401,E402
