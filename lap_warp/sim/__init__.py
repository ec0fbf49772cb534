"""Simulation: the batched MuJoCo Warp worlds (``core``), views of the robots
and bodies in them (``robot``), scenes built from several robot models
(``scene``), and the stream torch and Warp share (``streams``)."""

from lap_warp.sim.core import Sim, SimCfg, WarpPhysics, contact_bound  # noqa: F401
