"""Writing files so that a crash never leaves a half-written or lost one."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np

from assemblylearn.errors import RecordError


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


def open_h5(path: str | Path, *, what: str, schema: str) -> tuple[h5py.File, object]:
    """``path`` open for reading, checked to be an HDF5 file whose ``schema`` attribute is
    ``schema``, and its ``schema_version`` (a Python value, -1 if absent); a RecordError
    naming the file and ``what`` it should have been otherwise."""
    path = Path(path)
    if not path.exists():
        raise RecordError(f"{path}: no such {what} file")
    if path.stat().st_size == 0:
        raise RecordError(f"{path}: empty file, not a {what} file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise RecordError(f"{path}: not an HDF5 file ({exc})") from exc
    try:
        found = f.attrs.get("schema")
        if found != schema:
            raise RecordError(f"{path}: not a {what} file (attribute 'schema' is {found!r}, "
                              f"expected {schema!r})")
        version = f.attrs.get("schema_version", -1)
    except BaseException:
        f.close()
        raise
    return f, version.item() if isinstance(version, np.generic) else version
