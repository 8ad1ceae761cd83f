"""Loading frozen, keyword-only dataclass configs from TOML, rejecting unknown keys.

Every component config is a ``@dataclass(frozen=True, kw_only=True)``; nested configs
are dataclass-typed fields. ``from_mapping`` validates the keys against the dataclass
fields, converts lists to tuples, and lets each class check its values in
``__post_init__`` (raising ``ValueError``), which is turned into a ``ConfigError``
that names the source file and the dotted field path.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from assemblylearn.errors import ConfigError

T = TypeVar("T")


def _is_dataclass_type(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _convert(value: Any, tp: Any, where: str, source: str) -> Any:
    origin = typing.get_origin(tp)
    if _is_dataclass_type(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{source}: field '{where}' must be a table, got {value!r}")
        return from_mapping(tp, value, source=source, prefix=where)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{source}: field '{where}' must be a list, got {value!r}")
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{where}[{i}]", source) for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(
                f"{source}: field '{where}' must have {len(args)} elements, got {len(value)}"
            )
        return tuple(
            _convert(v, a, f"{where}[{i}]", source)
            for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if origin in (typing.Union, types.UnionType):
        members = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(value, members[0], where, source)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{source}: field '{where}' must be a number, got {value!r}")
        if not math.isfinite(value):  # no setting of the cell is infinite or undefined
            raise ConfigError(f"{source}: field '{where}' must be a finite number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{source}: field '{where}' must be an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: field '{where}' must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{source}: field '{where}' must be a string, got {value!r}")
        return value
    if origin is typing.Literal:
        allowed = typing.get_args(tp)
        if value not in allowed:
            raise ConfigError(f"{source}: field '{where}' must be one of {allowed}, got {value!r}")
        return value
    return value


# a dataclass field's metadata key: the value follows from other fields (the metadata says
# from what); configs never set it, ``to_mapping`` leaves it out
DERIVED = "derived"
# a dataclass field's metadata key: an optional table that ``to_mapping`` leaves out while
# it is None, so that configs written before it existed keep their digests
OMIT_IF_NONE = "omit_if_none"


def from_mapping(cls: type[T], data: Mapping[str, Any], *, source: str = "<config>",
                 prefix: str = "") -> T:
    """Build config ``cls`` from a mapping; unknown keys and bad values raise ConfigError.

    Missing keys take the dataclass defaults.
    """
    if not _is_dataclass_type(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    derived = sorted(k for k in data if k in fields and DERIVED in fields[k].metadata)
    if derived:
        k = derived[0]
        raise ConfigError(f"{source}: '{prefix + '.' if prefix else ''}{k}' is not set but "
                          f"derived ({fields[k].metadata[DERIVED]})")
    fields = {k: f for k, f in fields.items() if DERIVED not in f.metadata}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        dotted = ", ".join(f"'{prefix + '.' if prefix else ''}{k}'" for k in unknown)
        raise ConfigError(
            f"{source}: unknown key {dotted} in {cls.__name__}; "
            f"expected one of {sorted(fields)}"
        )
    kwargs = {}
    for key, value in data.items():
        where = f"{prefix}.{key}" if prefix else key
        kwargs[key] = _convert(value, hints[key], where, source)
    try:
        return cls(**kwargs)
    except ValueError as exc:
        where = f" in '{prefix}'" if prefix else ""
        raise ConfigError(f"{source}{where}: {exc}") from exc


def read_toml(path: str | Path) -> dict[str, Any]:
    """The tables of TOML file ``path``; ConfigError naming the file if it is none."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{path}: is a directory, expected a TOML file")
    try:
        return tomllib.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError as exc:
        raise ConfigError(f"{path}: no such config file") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a TOML file (TOML is UTF-8 text; byte {exc.start} is "
                          "not)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from exc


def read_toml_table(path: str | Path, table: str) -> dict[str, Any]:
    """One top-level table of a TOML file."""
    data = read_toml(path)
    if table not in data:
        raise ConfigError(f"{path}: missing table [{table}]")
    if not isinstance(data[table], dict):
        raise ConfigError(f"{path}: '{table}' must be a table")
    return dict(data[table])


def merged(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over``'s keys replacing its own, tables merged key by key."""
    out = dict(base)
    for k, v in over.items():
        out[k] = merged(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


def load_toml(cls: type[T], path: str | Path, *, table: str | None = None) -> T:
    """Load config ``cls`` from TOML file ``path`` (optionally from one top-level table)."""
    data = read_toml(path) if table is None else read_toml_table(path, table)
    return from_mapping(cls, data, source=str(path))


def to_mapping(cfg: Any) -> dict[str, Any]:
    """Config dataclass → plain dict (tuples become lists), the inverse of ``from_mapping``."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        if DERIVED in f.metadata:  # follows from the fields that are written
            continue
        v = getattr(cfg, f.name)
        if v is None and OMIT_IF_NONE in f.metadata:
            continue
        if dataclasses.is_dataclass(v):
            out[f.name] = to_mapping(v)
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    return out


def require(cond: bool, message: str) -> None:
    """Raise ConfigError(message) unless ``cond``: the one validator used in __post_init__
    (a user's error, with its one line; a ValueError too)."""
    if not cond:
        raise ConfigError(message)


def require_positive(name: str, value: float) -> None:
    """``value`` (the field ``name``) finite and > 0, else ConfigError."""
    require(math.isfinite(value) and value > 0, f"{name}: must be positive and finite, got {value!r}")


def require_non_negative(name: str, value: float) -> None:
    """``value`` (the field ``name``) finite and >= 0, else ConfigError."""
    require(math.isfinite(value) and value >= 0,
            f"{name}: must be non-negative and finite, got {value!r}")
