"""Learning: rsl-rl's runner and its adapter (``rl``), the graphed PPO update
(``ppo``), the training loop (``training``), several GPUs (``distributed``),
stopping on signals (``stopping``), progress records
(``progress``), demonstrations (``demos``) and the latent
action prior (``prior``)."""
