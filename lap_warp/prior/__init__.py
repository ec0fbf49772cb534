"""The latent action prior: expert demonstrations (``demos``), the autoencoder
fitted on one gait cycle of their actions and its frozen decoder
(``autoencoder``), and the command that fits it (``fit``: ``python -m
lap_warp.prior``)."""
