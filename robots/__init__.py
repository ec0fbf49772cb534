"""Robot models, their constants, demonstrations and learned priors."""
from pathlib import Path

ROBOTS_DIR = Path(__file__).resolve().parent
