"""The terms a task's MDP is declared with, by name: observation and
termination functions ``fn(task, robot, **params)`` that read one robot of
the task (``lap_warp.sim.robot.Robot``), and the managers that evaluate the
lists of them a ``TaskCfg`` holds."""

# Term modules that register into the other modules' tables (found by name in a config).
from lap_warp.mdp import height_scan, randomization, terrain_curriculum  # noqa: F401,E402
from lap_warp.mdp.reward_manager import reward_term  # noqa: F401,E402  (a task's own reward terms)
