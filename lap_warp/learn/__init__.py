"""Learning: rsl-rl's runner and its adapter (``rl``), its logger (``episode_log``) and
writers (``loggers``), the graphed PPO update (``ppo``), the training loop (``training``,
its arguments ``train_args``), several GPUs (``distributed``), stopping on signals
(``stopping``), progress records (``progress``), the whole-episode evaluations
(``evaluation``, with ``velocity_eval`` and ``terrain_eval``), behavioural cloning
(``bc``), and ``python -m lap_warp.learn.prior`` (the prior's fit, ``lap_warp.prior``)."""
