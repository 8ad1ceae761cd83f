"""One HDF5 file per subject holding its demonstrations, with a schema version.

Layout: root attributes ``schema = "assemblylearn.Demonstrations"``, ``schema_version``
and ``subject``; one group per demonstration, ``demo_00000``, ``demo_00001``, … in the
order they were added, each with datasets ``t``, ``pos``, ``quat``, ``pose`` (the
unwrapped Euler pose, for other readers) and attributes ``subtask``, ``rate_hz``,
``provenance``, ``layout_json``, ``metadata_json``.

Adding demonstrations never rewrites the existing file in place: a new file (old
groups copied, new ones added) is written beside it and renamed over it atomically,
so an interrupted write leaves the previous file intact.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from assemblylearn.demos.record import Demonstration
from assemblylearn.errors import RecordError
from assemblylearn.storage import atomic_h5, open_h5

SCHEMA = "assemblylearn.Demonstrations"
SCHEMA_VERSION = 1


def _write_demo(group: h5py.Group, demo: Demonstration) -> None:
    for name, arr in (("t", demo.t), ("pos", demo.pos), ("quat", demo.quat),
                      ("pose", demo.pose)):
        group.create_dataset(name, data=arr, compression="gzip", compression_opts=4,
                             shuffle=True)
    group.attrs["subtask"] = demo.subtask
    group.attrs["rate_hz"] = demo.rate_hz
    group.attrs["provenance"] = demo.provenance
    group.attrs["layout_json"] = json.dumps(demo.layout, sort_keys=True)
    group.attrs["metadata_json"] = json.dumps(demo.metadata, sort_keys=True)


def _open_checked(path: Path) -> h5py.File:
    f, version = open_h5(path, what="demonstrations", schema=SCHEMA)
    if isinstance(version, bytes | str) or version != SCHEMA_VERSION:
        f.close()
        raise RecordError(f"{path}: demonstrations schema_version {version!r}, this version "
                          f"reads the integer {SCHEMA_VERSION}")
    return f


def read_demonstrations(path: str | Path, *, subtask: str | None = None) -> list[Demonstration]:
    """All demonstrations in ``path`` in file order (optionally of one subtask)."""
    path = Path(path)
    with _open_checked(path) as f:
        if "subject" not in f.attrs:
            raise RecordError(f"{path}: root attribute 'subject' missing (the subject ID, e.g. 00)")
        subject = str(f.attrs["subject"])
        out = []
        for name in sorted(k for k in f if k.startswith("demo_")):
            g = f[name]
            where = f"{path}:/{name}"
            try:
                demo = Demonstration(
                    subject=subject, subtask=str(g.attrs["subtask"]),
                    t=_numbers(g, "t", where), pos=_numbers(g, "pos", where),
                    quat=_numbers(g, "quat", where), rate_hz=_number(g, "rate_hz", where),
                    layout=_json_attr(g, "layout_json", where),
                    provenance=str(g.attrs["provenance"]),
                    metadata=_json_attr(g, "metadata_json", where),
                    source=where)
            except KeyError as exc:
                raise RecordError(f"{where}: missing field {exc}") from exc
            if subtask is None or demo.subtask == subtask:
                out.append(demo)
        return out


def _numbers(g: h5py.Group, name: str, where: str) -> np.ndarray:
    data = g[name][()]
    arr = np.asarray(data)
    if arr.dtype.kind not in "fiu":
        raise RecordError(f"{where}: field '{name}' must hold numbers, got {arr.dtype} data")
    return arr.astype(np.float64)


def _number(g: h5py.Group, name: str, where: str) -> float:
    value = g.attrs[name]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bytes | str) or np.ndim(value) != 0:
        raise RecordError(f"{where}: attribute '{name}' must be a number, got {value!r}")
    return float(value)


def _json_attr(g: h5py.Group, name: str, where: str) -> dict[str, Any]:
    text = g.attrs[name]
    try:
        value = json.loads(text.decode() if isinstance(text, bytes) else str(text))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RecordError(f"{where}: attribute '{name}' is not valid JSON ({exc})") from None
    if not isinstance(value, dict):
        raise RecordError(f"{where}: attribute '{name}' must be a JSON object, got {text!r}")
    return value


def write_demonstrations(path: str | Path, demos: Sequence[Demonstration]) -> None:
    """Create (or replace) ``path`` holding exactly ``demos``, all of one subject."""
    _atomic_write(Path(path), [], demos)


def append_demonstrations(path: str | Path, demos: Iterable[Demonstration]) -> int:
    """Add ``demos`` after the ones already in ``path`` (created if absent); returns count."""
    path = Path(path)
    new = list(demos)
    existing = read_demonstrations(path) if path.exists() else []
    for d in new:
        clash = [e for e in existing if e.subtask == d.subtask and e.rate_hz != d.rate_hz]
        if clash:
            raise RecordError(f"{path}: its {d.subtask!r} demonstrations are at "
                              f"{clash[0].rate_hz:g} Hz, the new one at {d.rate_hz:g} Hz; "
                              f"resample it to {clash[0].rate_hz:g} Hz (--rate-hz)")
    _atomic_write(path, existing, new)
    return len(existing) + len(new)


def _atomic_write(path: Path, old: Sequence[Demonstration], new: Sequence[Demonstration]) -> None:
    allof = list(old) + list(new)
    if not allof:
        raise RecordError(f"{path}: nothing to write")
    subjects = {d.subject for d in allof}
    if len(subjects) != 1:
        raise RecordError(f"{path}: one subject per file, got {sorted(subjects)}")
    with atomic_h5(path) as f:
        f.attrs["schema"] = SCHEMA
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["subject"] = allof[0].subject
        for i, demo in enumerate(allof):
            _write_demo(f.create_group(f"demo_{i:05d}"), demo)
