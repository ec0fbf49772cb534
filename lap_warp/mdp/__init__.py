"""The terms a task's MDP is declared with, by name: observation and
termination functions ``fn(task, robot, **params)`` that read one robot of
the task (``lap_warp.robot.Robot``), and the managers that evaluate the
lists of them a ``TaskCfg`` holds."""
