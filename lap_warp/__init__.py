"""lap-warp: batched MuJoCo Warp legged locomotion with latent action priors.

The library's floors, each importing only those below it (tests/test_layering.py):
  base     errors, config, files, paths, math_utils, cli_args
  sim      the batched worlds, robot views and their RobotCfg, scenes
  prior    demonstrations, the action autoencoder and its frozen decoder
  mdp      the terms a task is declared with, and their managers
  task     the task loop (task), its config (task_cfg), the registry
  learn    rsl-rl's runner and adapter, PPO, training, evaluation, cloning
  output   rollouts, exports, videos, classic-MuJoCo playback, the web viewer
  front    the front ends' helpers (cli), tools, reproduce
No module of the library imports the built-in ``tasks`` or ``robots``.
"""

__version__ = "0.3.0"
