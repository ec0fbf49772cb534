"""Where project files are: config paths are relative to the project root."""

from __future__ import annotations

from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent


def resolve_path(path: str | Path) -> Path:
    """An absolute path as given; a relative one from the project root (so a
    config means the same file whatever the working directory)."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else PROJECT_ROOT / p
