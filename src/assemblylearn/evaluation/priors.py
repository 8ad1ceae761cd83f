"""Where a stage starts besides its nominal point: the simulated twin's optimized skill
(``optimize --prior-from``) and what other subjects of the same cell found (lending).

A stage's first trial is the skill the robot already has, its nominal point
(``nominal_point``: brought into the stage's ranges). A twin's skill runs before it (the
stage still returns the nominal point if it sees no success); a lent point runs after it.

Lending: stage 2's stiffness and the push's depth below the learned push, K_z and α concern
the same gear, shaft and installed gear for every subject (``TRANSFERABLE``); x, y, ψ and
stage 2's depth follow a subject's own demonstrations and layout and never transfer. The
subjects of a campaign run in waves of a fixed size (``waves``); a subject borrows the
median of what the subjects of the waves before its own returned (``lenders``,
``lending``). The waves depend on the wave size alone, so a campaign's result does not
depend on its worker count, and nothing of the borrower, nor any subject's executions or
layout, enters its prior.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from assemblylearn.errors import OptimizationError, RecordError
from assemblylearn.evaluation.results import SubjectResult
from assemblylearn.optimization.space import (
    ROTATIONAL_STIFFNESS,
    SEARCH_PREFIX,
    SHARED_STIFFNESS,
    TRANSLATIONAL_STIFFNESS,
    SearchSpace,
)
from assemblylearn.skill.skill import SubtaskParameters

Prior = Mapping[str, Mapping[str, float]]

TRANSFERABLE = {"stage2": (*TRANSLATIONAL_STIFFNESS, *ROTATIONAL_STIFFNESS, *SHARED_STIFFNESS),
                "push": ("z_offset_m", "k_z_n_per_m", "alpha_rad")}


def nominal_point(space: SearchSpace, values: Mapping[str, float]
                  ) -> tuple[dict[str, float], list[str]]:
    """``values`` (a superset of the space's names) brought into the box, and the names
    that had to be moved."""
    point, moved = {}, []
    for p in space.parameters:
        v = float(values[p.name])
        point[p.name] = min(max(v, p.low), p.high)
        if point[p.name] != v:
            moved.append(p.name)
    return point, moved


def push_reference(nominal: dict[str, float], push: SearchSpace) -> dict[str, float] | None:
    """The robot's own push ``nominal`` where no pushing trial runs it (it lies outside
    ``push``'s ranges, so trial 0 runs it brought into them); None where trial 0 is it."""
    return nominal if nominal_point(push, nominal)[1] else None


def _other_point(space: SearchSpace, first: dict[str, float], values: Mapping[str, float]
                 ) -> list[dict[str, float]]:
    """The nominal point ``first`` with ``values`` over it, in the box; [] if nothing is
    given or it is the nominal point."""
    if not values:
        return []
    point, _ = nominal_point(space, {**first, **{k: v for k, v in values.items() if k in first}})
    return [] if point == first else [point]


# ----------------------------------------------------------------------------- lending
def transferable(insert_best: Mapping[str, float], push_best: Mapping[str, float] | None, *,
                 push_final_z_m: float) -> dict[str, dict[str, float]]:
    """Per stage, the returned parameters that transfer (``TRANSFERABLE``); the push only
    where it returned one of its own trials (``push_best``; None: skipped, or the nominal
    push kept), its depth as the offset below the learned push's final height."""
    out = {"stage2": {k: float(v) for k, v in insert_best.items() if k in TRANSFERABLE["stage2"]}}
    if push_best is not None:
        out["push"] = {"z_offset_m": float(push_best["z_m"]) - push_final_z_m,
                       "k_z_n_per_m": float(push_best["k_z_n_per_m"]),
                       "alpha_rad": float(push_best["alpha_rad"])}
    return {k: v for k, v in out.items() if v}


def lent(prior: Prior | None, stage: str) -> dict[str, float]:
    """The prior's values for ``stage``, only under names that transfer."""
    given = (prior or {}).get(stage, {})
    return {k: float(v) for k, v in given.items() if k in TRANSFERABLE[stage]}


def lent_point(space: SearchSpace, first: dict[str, float], values: Mapping[str, float]
               ) -> list[dict[str, float]]:
    """The lent point to run after the nominal one ``first``; [] if none differs."""
    return _other_point(space, first, values)


def waves(subjects: int, wave: int) -> list[list[int]]:
    """The subjects in the order they may run: one wave of all without lending (``wave``
    0); else waves of ``wave`` subjects, each run after the waves before it finished."""
    w = wave or subjects
    return [list(range(k, min(k + w, subjects))) for k in range(0, subjects, w)]


def lenders(index: int, wave: int) -> list[int]:
    """The subjects subject ``index`` borrows from: those of the waves before its own
    (none without lending). They depend on the wave size alone, never on the worker count
    or on which subject happened to finish first."""
    return list(range(index - index % wave)) if wave else []


def lending(results: Sequence[Path], borrower: str) -> dict[str, dict[str, float]]:
    """The prior ``borrower`` starts from: per stage and parameter, the median of what its
    lenders' optimizations returned that transfers (``SubjectResult.lends``), read from
    their finished results (``results``: their ``subjects/ID.json``) and nothing else."""
    found: dict[str, dict[str, list[float]]] = {}
    for path in results:
        try:
            done = json.loads(path.read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            raise RecordError(f"{path}: lends to subject {borrower} but has not finished") from None
        for stage, values in SubjectResult.from_json(done, source=str(path)).lends.items():
            for name, v in values.items():
                if name in TRANSFERABLE.get(stage, ()):  # nothing else, whoever wrote it
                    found.setdefault(stage, {}).setdefault(name, []).append(float(v))
    return {stage: {name: float(np.median(v)) for name, v in sorted(values.items())}
            for stage, values in sorted(found.items())}


# ----------------------------------------------------------------------------- the twin
def twin_points(twin: Mapping[str, SubtaskParameters] | None, stage: str, *,
                insert_final: np.ndarray, push_final: np.ndarray, k_default: np.ndarray,
                insert_best: Mapping[str, float] | None = None,
                bounded: bool = False) -> dict[str, float]:
    """The twin's optimized skill as a point of ``stage`` for this subject's cell: its
    offsets from the learned skill applied to this skill's own learned final poses
    (``insert_final``, ``push_final``: x, y, z, φ, θ, ψ; the same task taught, its own
    layout), its stiffness (``k_default`` where it kept the controller's) and wiggle as
    they are; {} without a twin. Stage 2 takes x, y, ψ from this cell's stage 1
    (``insert_best``), not from the twin. A twin's push whose force where blocked was
    bounded (``max_pressing_force_n``) is refused where this cell's pushes are not
    (``bounded`` false): its depth would press harder here."""
    if not twin:
        return {}
    xf, pf = insert_final, push_final
    if stage == "push":
        p = twin.get("push")
        if p is None:
            return {}
        if p.max_pressing_force_n is not None and not bounded:
            raise OptimizationError(
                f"the twin's push pressed with at most {p.max_pressing_force_n:.1f} N where the "
                "gear was blocked, this cell's would not: set [optimization.push] "
                "blocked_force_fraction as the twin's scenario does")
        k = p.stiffness if p.stiffness is not None else tuple(float(v) for v in k_default)
        return {"z_m": float(pf[2]) + p.dz_final_m, "k_z_n_per_m": float(k[2]),
                "alpha_rad": float(p.wiggle_amplitude_rad)}
    ins = twin.get("insert")
    if ins is None:
        return {}
    if stage == "stage1":  # with the search the twin tuned, where it searched
        searched = {} if ins.search is None else {
            SEARCH_PREFIX + k: float(v) for k, v in ins.search.to_dict().items()}
        return {"x_m": float(xf[0]) + ins.dx_m, "y_m": float(xf[1]) + ins.dy_m,
                "psi_rad": float(xf[5]) + ins.dpsi_rad, **searched}
    k = ins.stiffness if ins.stiffness is not None else tuple(float(v) for v in k_default)
    named = {n: float(k[i]) for i, n in enumerate(TRANSLATIONAL_STIFFNESS + ROTATIONAL_STIFFNESS)}
    named |= {SHARED_STIFFNESS[0]: float(k[0]), SHARED_STIFFNESS[1]: float(k[3])}
    return {**dict(insert_best or {}), "z_m": float(xf[2]) + ins.dz_final_m, **named}


def twin_first(space: SearchSpace, first: dict[str, float], point: Mapping[str, float], *,
               runs: int = 1) -> list[dict[str, float]]:
    """The twin's point (in the box, the nominal one's values where it names none) to run
    ``runs`` times before the nominal point ``first``; [] without a twin or where it is the
    nominal point."""
    return _other_point(space, first, point) * runs
