"""Built-in tasks; importing this package registers them."""

from tasks import a1_flat  # noqa: F401
from tasks import h1_walk  # noqa: F401
from tasks import a1x2_rod  # noqa: F401
from tasks import gym  # noqa: F401
