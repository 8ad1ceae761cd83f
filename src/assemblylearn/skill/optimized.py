"""The optimized skill, stored beside the nominal one in ``skill-ID.h5``.

Optimization changes parameters, not the learned setpoints, so the optimized skill is the
nominal skill plus a group ``optimized/`` holding, per subtask, its ``SubtaskParameters``
(JSON) and where they came from. Writing copies the file to a temporary one with the new
group and renames it over the original: the nominal skill is never at risk.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py

from assemblylearn.errors import RecordError
from assemblylearn.skill.nominal import load_nominal_skill
from assemblylearn.skill.skill import SubtaskParameters
from assemblylearn.storage import atomic_h5


def save_optimized_parameters(path: str | Path, parameters: Mapping[str, SubtaskParameters],
                              provenance: dict[str, Any]) -> None:
    """Add (or replace) the optimized parameters in the skill file ``path``."""
    path = Path(path)
    load_nominal_skill(path)  # it must be a valid skill file first
    with h5py.File(path, "r") as src, atomic_h5(path) as dst:
        for k, v in src.attrs.items():
            dst.attrs[k] = v
        for name in src:
            if name != "optimized":
                src.copy(src[name], dst, name=name)
        g = dst.create_group("optimized")
        g.attrs["provenance_json"] = json.dumps(provenance, sort_keys=True)
        for sub, p in parameters.items():
            g.attrs[f"{sub}_json"] = json.dumps(p.to_dict(), sort_keys=True)


def load_optimized_parameters(path: str | Path) -> dict[str, SubtaskParameters]:
    """The optimized parameters per subtask; RecordError if the skill was not optimized."""
    path = Path(path)
    load_nominal_skill(path)
    with h5py.File(path, "r") as f:
        if "optimized" not in f:
            raise RecordError(f"{path}: no optimized skill yet (run 'assemblylearn optimize')")
        g = f["optimized"]
        out = {}
        for key in g.attrs:
            if key.endswith("_json") and key != "provenance_json":
                try:
                    out[key[: -len("_json")]] = SubtaskParameters.from_dict(
                        json.loads(str(g.attrs[key])))
                except (KeyError, ValueError) as exc:
                    raise RecordError(f"{path}:/optimized: bad parameters {key} ({exc})") from exc
        return out


def has_optimized_parameters(path: str | Path) -> bool:
    """Whether the skill file at ``path`` holds an ``optimized/`` group."""
    try:
        with h5py.File(path, "r") as f:
            return "optimized" in f
    except OSError:
        return False
