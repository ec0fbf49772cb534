"""lap-warp: batched MuJoCo Warp legged locomotion with latent action priors."""

import warp as wp

# Kernel compilation is reported once by the front ends, not per module.
wp.config.quiet = True
if hasattr(wp, "LOG_WARNING"):
    wp.config.log_level = wp.LOG_WARNING

__version__ = "0.1.0"
