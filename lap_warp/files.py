"""Atomic file writes: a reader (or a crash) never sees half a file.

Everything the project writes that someone may read while it is written, or
that must survive a crash (checkpoints, demonstrations, priors, exports,
results), goes through ``atomic_path``.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path

from lap_warp.errors import LapWarpError


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; on success it is flushed to
    disk and renamed onto ``path``, on any error it is removed and ``path``
    is untouched. The temporary name (``.<stem>.<random>.tmp<suffix>``) keeps
    the suffix, for writers that pick the format from it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes owner-only files; these are shared data
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def check_writable(path, what: str) -> None:
    """Raise unless files can be made at ``path`` (a folder, made later if
    absent): tried with a temporary file in it, or in its nearest existing
    parent, removed at once. Permission bits alone do not tell (root ignores
    them; a read-only mount does not)."""
    path = Path(path)
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise LapWarpError(f"{what} {path}: {existing} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as e:
        raise LapWarpError(f"{what} {path} is not writable: {e.strerror or e} ({existing})") from None


def check_output_file(path, what: str, overwrite: bool | None = None) -> None:
    """Raise unless a file can be written at ``path`` (its folder made later
    if absent): checked before long work, so that its result is not lost.
    ``overwrite`` False: an existing file is refused too (the command's
    ``--overwrite`` replaces it); None: the caller decides elsewhere."""
    path = Path(path)
    if path.is_dir():
        raise LapWarpError(f"{what} {path}: a folder, not a file")
    if overwrite is False and path.exists():
        raise LapWarpError(f"{what} {path} exists; pass --overwrite to replace it, or choose another {what}")
    check_writable(path.parent, what)


def write_json(path, data, indent: int | None = 1) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=indent) + "\n")
