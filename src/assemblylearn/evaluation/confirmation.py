"""The re-runs that end a stage: which points a stage confirms, how their re-runs are
made, and which point the stage then returns (``optimize_skill`` runs them).

The push's confirmation re-runs its best successes at tooth phases of their own; an
insertion stage's (``InsertionConfirmConfig``) re-runs its best successes and its nominal
point with the setpoint moved a placement error's length. The re-runs' points are the
candidates' parameters with a ``REPEAT`` number, which only draws the phase or the shift,
so a resumed re-run runs as it was first run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from assemblylearn.optimization.recommend import rank
from assemblylearn.optimization.space import Parameter, SearchSpace
from assemblylearn.optimization.trial import TrialEntry, TrialOutcome

CONFIRM = "confirm"  # the push's re-runs of its best candidates
REPEAT = "repeat"  # the confirmation's extra parameter: the re-run's number
INSERT_STAGES = ("stage1", "stage2")


def confirm_store(stage: str) -> str:
    """The store of an insertion stage's re-runs (``InsertionConfirmConfig``)."""
    return f"{stage}-confirm"


# every store of a subject's optimization, in the order its trials run
CHAIN = ("stage1", confirm_store("stage1"), "stage2", confirm_store("stage2"), "push", CONFIRM)


def confirmation_space(push: SearchSpace, runs: int,
                       reference: dict[str, float] | None = None) -> SearchSpace:
    """The push's space, widened to hold ``reference`` (the nominal push, where it lies
    outside the ranges), and the re-run's number (which only draws the tooth phase)."""
    params = tuple(p if reference is None else
                   dataclasses.replace(p, low=min(p.low, reference[p.name]),
                                       high=max(p.high, reference[p.name]))
                   for p in push.parameters)
    return SearchSpace(params + (Parameter(name=REPEAT, low=0.0, high=float(max(runs, 1)),
                                           unit="-"),))


def confirmation_points(candidates: list[TrialEntry], runs: int,
                        reference: dict[str, float] | None = None) -> list[dict[str, float]]:
    """Each candidate's re-runs, then the nominal push's (``reference``; none if None)."""
    points = [c.params for c in candidates] + ([] if reference is None else [reference])
    return [{**p, REPEAT: float(j)} for p in points for j in range(1, runs + 1)]


def returned_push(best: TrialEntry, pick: TrialEntry | None, reference: dict[str, float] | None
                  ) -> tuple[dict[str, float], str]:
    """The push the optimization returns, and why it kept the nominal one ("" if it did not):
    the confirmation's ``pick`` where one ran and chose; else the push search's ``best``,
    unless no pushing trial succeeded and the robot's own push (``reference``) lay outside
    the ranges, so that ``best`` is trial 0 brought into them: then the nominal push. The
    one rule for ``optimize_subject`` and the curves' anytime skill."""
    if pick is not None:
        kept = "" if pick.params != reference else "the nominal push succeeded in a larger share"
        return dict(pick.params), kept
    if best.penalized and reference is not None:
        return dict(reference), "no pushing trial succeeded"
    return dict(best.params), ""


def _successes(ranked: list[TrialEntry]) -> list[TrialEntry]:
    """The successes of ``ranked``, each point once (a twin's point may run more than once:
    its first-ranked run stands for it)."""
    out: list[TrialEntry] = []
    for e in ranked:
        if not e.penalized and all(e.params != c.params for c in out):
            out.append(e)
    return out


def push_candidates(trials: list[TrialEntry], space: SearchSpace, rule: str, *, seed: int,
                    n: int) -> list[TrialEntry]:
    """The push's best ``n`` points the robot saw succeed, ranked by ``rule``."""
    return _successes(rank(trials, space, rule, seed=seed))[:n]


def insertion_candidates(trials: list[TrialEntry], space: SearchSpace, rule: str, *,
                         seed: int, n: int, nominal: int) -> list[TrialEntry]:
    """An insertion stage's points to confirm: its best ``n`` successes ranked by ``rule``,
    then its nominal trial (number ``nominal``) where it succeeded and is not one of them;
    [] where fewer than two points would be compared."""
    out = _successes(rank(trials, space, rule, seed=seed, nominal=nominal))[:n]
    own = next((t for t in trials if t.index == nominal), None)
    if own is not None and not own.penalized and all(c.params != own.params for c in out):
        out.append(own)
    return out if len(out) > 1 else []


def confirm_shifts(runs: int, shift_m: float, seed: int) -> list[tuple[float, float]]:
    """The re-runs' setpoint shifts [m]: ``runs`` directions evenly around the circle, the
    first drawn from ``seed``, each ``shift_m`` long."""
    start = float(np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi))
    return [(shift_m * float(np.cos(a)), shift_m * float(np.sin(a)))
            for a in start + 2.0 * np.pi * np.arange(runs) / max(runs, 1)]


def shifted_objective(objective: Callable[[dict[str, float]], TrialOutcome],
                      shifts: list[tuple[float, float]]
                      ) -> Callable[[dict[str, float]], TrialOutcome]:
    """``objective`` at a re-run's point: its setpoint moved by its ``REPEAT``'s shift."""
    def run(params: dict[str, float]) -> TrialOutcome:
        dx, dy = shifts[int(params[REPEAT]) - 1]
        point = {k: v for k, v in params.items() if k != REPEAT}
        return objective({**point, "x_m": point["x_m"] + dx, "y_m": point["y_m"] + dy})

    return run
