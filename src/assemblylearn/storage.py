"""Writing files so that a crash never leaves a half-written or lost one."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import h5py


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# new files get the mode the user's umask gives (``mkstemp`` alone makes them 0600)
FILE_MODE = 0o666 & ~_umask()
DIR_MODE = 0o777 & ~_umask()


def temp_beside(path: str | Path) -> tuple[int, str]:
    """A new temporary file in ``path``'s folder (so that renaming it over ``path`` is
    atomic), with the mode a file created by the user would have: (fd, name)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.fchmod(fd, FILE_MODE)
    return fd, tmp


@contextmanager
def atomic_h5(path: str | Path) -> Iterator[h5py.File]:
    """An HDF5 file to fill; it replaces ``path`` only once complete and on disk.

    The data go to a temporary file beside ``path`` (same file system), which is fsync'ed
    and renamed over ``path``; on any error it is removed and ``path`` stays as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = temp_beside(path)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as f:
            yield f
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
