"""Stage 1's re-centring: the next trial where the last one's search found the hole.

A search by touch that went onto the shaft tells the robot where the hole is, in its own
measurements: the TCP's x, y (and its turn about z) with the gear held on the shaft, less
the insertion's final setpoint (``costs.found_shift``, journaled as the verified J#2's
``found_*`` terms). The Bayesian optimization reads only J, in which that distance is one
bounded term (``d_found_m``) without its direction; so where a success was found more than
``min_shift_m`` from where it was aimed, the next trial is the same point moved by what the
search found (clipped into the stage's box): an insertion aimed at the hole, which a
skilled integrator would program next. Once a success was aimed within ``min_shift_m`` of
where its search found the hole, the stage knows where the hole is: nothing more is
proposed, and the engine goes on (a later success far off would only aim there again).

Nothing here reads the simulator: the terms and the cost's verdict (``penalized``) are the
robot's, a trial's status (the simulator's verdict) is never read, and the
proposal is a function of the stored trials alone (``loop.run_optimization``'s
``propose``), so a resumed stage proposes what the uninterrupted one did.

Written here: a re-centring step on a search's own measurement is a few lines that no
optimization library has.
"""

from __future__ import annotations

import math

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization.config import OptimizationConfig
from assemblylearn.optimization.costs import FOUND_TERMS
from assemblylearn.optimization.loop import Propose
from assemblylearn.optimization.space import SearchSpace
from assemblylearn.optimization.trial import TrialEntry

# stage 1's parameters the found shift moves: the final setpoint's x, y [m] and ψ [rad]
MOVED = ("x_m", "y_m", "psi_rad")


def _found_xy(trial: TrialEntry) -> tuple[float, float] | None:
    """Where the cost saw ``trial`` succeed with its search finding the hole, from where it
    aimed in x, y [m]; None if it did not (penalised: the robot's view, never the
    simulator's verdict; or no search found the hole)."""
    terms = trial.terms
    if trial.penalized or not all(k in terms for k in FOUND_TERMS[:2]):
        return None
    return terms[FOUND_TERMS[0]], terms[FOUND_TERMS[1]]


def recentred(trial: TrialEntry, space: SearchSpace, min_shift_m: float) -> dict[str, float] | None:
    """``trial``'s parameters moved to where its search found the hole, clipped into
    ``space``; None unless the cost saw it succeed (not penalised: the robot's view, never
    the simulator's verdict), its probe found the hole more than ``min_shift_m`` off in
    x, y, and the move changes the point (not all of it clipped away)."""
    xy = _found_xy(trial)
    if xy is None or math.hypot(*xy) <= min_shift_m:
        return None
    shift = dict(zip(MOVED, (*xy, trial.terms.get(FOUND_TERMS[2], 0.0)), strict=True))
    bounds = {p.name: (p.low, p.high) for p in space.parameters}
    out = dict(trial.params)
    for name, d in shift.items():
        if name in out:
            lo, hi = bounds[name]
            out[name] = min(hi, max(lo, out[name] + d))
    moved = math.hypot(out["x_m"] - trial.params["x_m"], out["y_m"] - trial.params["y_m"])
    return out if moved > min_shift_m / 2 else None


def went_in(trial: TrialEntry, min_shift_m: float) -> bool:
    """Whether the cost saw ``trial`` succeed with its search finding the hole within
    ``min_shift_m`` of where it aimed."""
    xy = _found_xy(trial)
    return xy is not None and math.hypot(*xy) <= min_shift_m


def recentring(space: SearchSpace, min_shift_m: float) -> Propose:
    """The loop's ``propose``: the last trial re-centred (``recentred``), until a trial went
    straight in (``went_in``), and never a point a trial already ran at
    (``SearchSpace.same_point``). Only the last trial is read: a success followed
    by a failure (a twin's point, then the nominal one) leaves the engine to go on."""
    def propose(trials: list[TrialEntry]) -> dict[str, float] | None:
        if not trials or any(went_in(t, min_shift_m) for t in trials):
            return None
        point = recentred(trials[-1], space, min_shift_m)
        if point is None:
            return None
        return None if any(space.same_point(t.params, point) for t in trials) else point

    return propose


def stage1_recentring(space: SearchSpace, cfg: OptimizationConfig, searches: bool
                      ) -> Propose | None:
    """Stage 1's ``propose`` where ``cfg.stage1.recentre`` asks for it (None otherwise); an
    insertion that does not search (``searches``), or a J#2 that does not read the search
    (``variant = "paper"``), has nothing to re-centre from."""
    if not cfg.stage1.recentre:
        return None
    if not searches or cfg.insertion_cost.variant != "verified":
        raise OptimizationError("[optimization.stage1] recentre: re-centres on where a search by "
                                "touch found the hole, which needs [search] enabled and "
                                "[optimization.insertion_cost] variant = \"verified\"")
    return recentring(space, cfg.stage1.recentre_min_m)
