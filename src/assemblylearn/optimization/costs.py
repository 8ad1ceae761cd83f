"""The costs J#2 (insertion) and J#3 (pushing) of paper eqs. 2–10, to be maximised.

A cost reads only what a sensorless robot knows about its own trial: the measured TCP pose
(``x_pos``, ``x_quat``), its setpoint (``xd_pos``, ``xd_quat``), the force estimate
``f_hat = K (x_d − x)`` (the force the robot applies), time, the robot's own failure
signals, and for an insertion that searched by touch the search's account of what it did
(``skill.account.SearchAccount``: its phases and time, decided from those same measurements). It
never reads the simulator's ground truth (``truth``), the backend's ``summary``, nor
``status``.

Failures (paper §V-C): the robot knows that a trial failed when

* its controller stopped it: the record's ``failure_kind`` is one the robot sees
  (``safety stop``, ``instability``, ``timeout``: ``ROBOT_FAILURES``), at ``failure_time_s``;
  a simulator's own trouble (``FailureKind.SIMULATION``) is labelled ``simulation`` (see
  ``robot_failure``), and an optimization sets such a trial aside instead of scoring it;
* or its height error e_z(t) = |x_z^d(t) − x_z(t)| rose above the threshold ē_z (eq. 8)
  and stayed above it to the end of what ran: its TCP ended held off its setpoint, at the
  time it went over for good (``ez_test = "held"``; ``"first"``: at the first sample over
  ē_z, eq. 8 as written, which also fails a gear that hung at the mouth for a moment and
  slid on; see ``InsertionCostConfig.ez_test``).

* for the push, given the height at which the taught pushes ended (``home_z_m``: the
  learned final pose x_f#3, where every demonstration left the gear seated): its TCP ended
  more than ``PushCostConfig.home_tolerance_m`` above that height (``NOT_HOME_FAILURE``), at
  the end of what it ran. A sensorless robot knows both numbers: it measures its own pose,
  and the parts' height does not change when they are re-placed on the table. Without the
  test, J#3 cannot tell a push that stopped 2 mm short, the gear's teeth on the installed
  gear's or its hub on a burr, from one that pressed home: both press with some force and
  end near their setpoint (``home_tolerance_m = 0`` turns it off: the paper's J#3 as
  written).

The earlier of these is the failure time t; the trial is taken to stop there (the robot
returns to the subtask's start), so every term is the maximum over samples with time ≤ t,
and the penalty is L = e^{−t/T} (T the subtask time); L = 0 without a failure. A reason
from the simulator's monitors (``blocked: ...``, ``off the shaft: ...``, ``not meshed:
...``) is a verdict about the true state, which the robot does not have: for the cost such a
trial simply ran to its end, and only the e_z test can fail it.

Each term is divided by its reference scale from the config, so the gains are unitless:
J#2 = −(G_xy e_xy/s_xy + G_z e_z/s_z + G_ψ e_ψ/s_ψ + G_f e_f/s_f + G_L L) and
J#3 = −(G_z e_z/s_z + G_ψ e_ψ/s_ψ + G_f e_f/s_f + G_L L), with

* e_xy = max √((x_x^d − x_x)² + (x_y^d − x_y)²) [m] (eq. 3),
* e_z = max |x_z^d − x_z| [m] (eq. 4),
* e_ψ = max |rotation about world z from x_d to x| [rad] (eq. 5): the z component of the
  world-frame rotation vector (``rotvec_error``), the orientation error the impedance law
  acts on, rather than a difference of Euler angles,
* e_f = max ‖f̂_xyz‖ [N] for the insertion (eq. 6), e_f = max |f_z^d − f̂_z| [N] for the
  pushing (eq. 10) with f_z^d = −``force_n`` (pressing down is a negative f̂_z), taken over
  the samples from the robot's first press on (see ``PushCostConfig.force_window_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization.cost_config import InsertionCostConfig, PushCostConfig
from assemblylearn.seam.record import FailureKind, TrialRecord
from assemblylearn.seam.rotations import rotvec_error
from assemblylearn.skill.account import SearchAccount

FloatArray = NDArray[np.float64]

ROBOT_FAILURES = ("safety stop", "instability", "timeout")  # and the search's (FailureKind)
EZ_FAILURE = "e_z over threshold"
NOT_HOME_FAILURE = "not home"


@dataclass(frozen=True, kw_only=True)
class CostResult:
    """One trial's cost.

    value: J (to maximise; ≤ 0).
    terms: the raw terms, ``e_xy_m`` (insertion only), ``e_z_m``, ``e_psi_rad``, ``e_f_n``
        and the penalty ``L`` (unitless), each before its gain and reference scale.
    failure: "" when the robot saw no failure, else one of ``ROBOT_FAILURES``,
        ``SIMULATION_FAILURE``, ``EZ_FAILURE`` or ``NOT_HOME_FAILURE``.
    failure_time_s: when the robot saw the failure [s], or None.
    """

    value: float
    terms: dict[str, float] = field(default_factory=dict)
    failure: str = ""
    failure_time_s: float | None = None

    @property
    def penalized(self) -> bool:
        return bool(self.failure)


SIMULATION_FAILURE = "simulation"


def robot_failure(record: TrialRecord, *, probe_counts: bool = True) -> str:
    """The failure the cost counts: one the robot itself signalled (one of
    ``ROBOT_FAILURES``, or the search's), or ``SIMULATION_FAILURE`` for the simulator's own
    trouble; "" for none, and for the simulator's verdicts on the true state, which the
    robot cannot see. The record's ``failure_kind`` decides (older records get theirs when
    they are read, ``FailureKind.of_legacy``).

    A simulator event is labelled apart from the robot's failures (``CostResult.failure``);
    an optimization sets such a trial aside (``optimization.trial.ABANDONED``).
    """
    kind = record.failure_kind
    if kind is None or (kind is FailureKind.NOT_ENGAGED and not probe_counts):
        return ""
    if kind.robot_sees:
        return kind.value
    return SIMULATION_FAILURE if kind is FailureKind.SIMULATION else ""


def failure_penalty(failure_time_s: float, subtask_time_s: float) -> float:
    """L = e^{−t/T} (eq. 8): 1 for a failure at the start, e^{−1} at the subtask time."""
    return math.exp(-max(failure_time_s, 0.0) / subtask_time_s)


def height_error_m(record: TrialRecord) -> FloatArray:
    """e_z(t) = |x_z^d(t) − x_z(t)| [m], shape (n,)."""
    return np.abs(np.asarray(record.xd_pos)[:, 2] - np.asarray(record.x_pos)[:, 2])


def ez_exceedance_time_s(record: TrialRecord, threshold_m: float,
                         skip: NDArray[np.bool_] | None = None, *, test: str = "first"
                         ) -> float | None:
    """When e_z(t) > ``threshold_m`` fails the trial [s], among the samples ``skip`` does
    not mark, or None: ``first``, its first sample over; ``held``, the first of the samples
    over it that run without a break to the last one (the TCP ended held off its setpoint)."""
    ez = height_error_m(record)
    t = np.asarray(record.t, dtype=float)
    if skip is not None:
        ez, t = ez[~skip], t[~skip]
    over = np.isfinite(ez) & (ez > threshold_m)
    if test == "held":
        if not over.size or not over[-1]:
            return None
        below = np.flatnonzero(~over)
        return float(t[below[-1] + 1]) if below.size else float(t[0])
    first = np.flatnonzero(over)
    return float(t[first[0]]) if first.size else None


def _check_shapes(record: TrialRecord) -> int:
    n = int(np.asarray(record.t).shape[0])
    expected = {"x_pos": (n, 3), "xd_pos": (n, 3), "x_quat": (n, 4), "xd_quat": (n, 4),
                "f_hat": (n, 6)}
    for name, shape in expected.items():
        got = np.shape(getattr(record, name))
        if got != shape:
            raise OptimizationError(f"trial record ({record.subtask}): {name} has shape {got}, "
                                    f"expected {shape} for {n} samples")
    return n


def _max_finite(values: FloatArray) -> float:
    """Maximum over the finite entries; 0 if there are none (a record cut at its first sample)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.max()) if v.size else 0.0


SEARCH_PRESSING = ("spiral", "sweep")  # the search's phases that press on a surface
# where the search found the gear on the shaft, from the insertion's final setpoint: terms
# of J#2's verified variant that J does not read (stage 1's re-centring does)
FOUND_TERMS = ("found_dx_m", "found_dy_m", "found_dpsi_rad")


def search_phases(record: TrialRecord) -> list[dict[str, float | str]]:
    """The search's phases (name, t0_s, t1_s) of an insertion that searched, else []."""
    acct = SearchAccount.of(record)
    return [] if acct is None else list(acct.phases)


SEARCH_TERM_BOUND = 1.5


def bounded(x: float) -> float:
    """B tanh(x / B) with B = ``SEARCH_TERM_BOUND``: x near 0 (slope 1), never above B. The
    verified J#2's search terms are bounded so that a trial the robot saw succeed scores
    above every one it saw fail (the four error terms at most ~1 each and both search terms
    at most 1.5 stay under G_L e^{−1} ≈ 7.4): BO's penalty level and the recommendation
    rely on that order."""
    return SEARCH_TERM_BOUND * math.tanh(x / SEARCH_TERM_BOUND)


def found_shift(record: TrialRecord) -> dict[str, float]:
    """Where the search found the gear on the shaft relative to the insertion's final
    setpoint (``SearchAccount``: ``planned_xy_m``, ``found_xy_m``, ``found_dpsi_rad``, all
    measured or commanded by the robot): ``found_dx_m``, ``found_dy_m`` [m] and, where the
    account has it, ``found_dpsi_rad``; {} when it did not find it."""
    acct = SearchAccount.of(record)
    if acct is None or acct.found_xy_m is None or acct.planned_xy_m is None:
        return {}
    d = np.subtract(acct.found_xy_m, acct.planned_xy_m, dtype=float)
    out = {FOUND_TERMS[0]: float(d[0]), FOUND_TERMS[1]: float(d[1])}
    if acct.found_dpsi_rad is not None:
        out[FOUND_TERMS[2]] = float(acct.found_dpsi_rad)
    return out


def found_distance_m(record: TrialRecord) -> float:
    """How far from the insertion's final setpoint the search found the gear on the shaft
    [m]; 0 when it did not find it (the failure's penalty speaks then)."""
    d = found_shift(record)
    return float(np.hypot(d[FOUND_TERMS[0]], d[FOUND_TERMS[1]])) if d else 0.0


def _in_phases(t: FloatArray, phases: list[dict[str, float | str]], names: tuple[str, ...]
               ) -> NDArray[np.bool_]:
    inside = np.zeros(t.shape, dtype=bool)
    for ph in phases:
        if ph.get("phase") in names:
            inside |= (t >= float(ph["t0_s"]) - 1e-9) & (t <= float(ph["t1_s"]) + 1e-9)
    return inside


def search_time_before(phases: list[dict[str, float | str]], t: float) -> float:
    """Time spent in the search's pressing phases before ``t`` [s]."""
    return sum(max(0.0, min(t, float(ph["t1_s"])) - float(ph["t0_s"]))
               for ph in phases if ph.get("phase") in SEARCH_PRESSING)


def _failure(record: TrialRecord, threshold_m: float, *, probe_counts: bool = True,
             ez_skip: tuple[str, ...] = (), ez_test: str = "held",
             deep_z_m: float | None = None) -> tuple[str, float | None]:
    """The failure the robot sees first and its time, or ("", None). ``ez_skip``: search
    phases left out of the e_z test; ``ez_test``: ``InsertionCostConfig.ez_test``;
    ``deep_z_m``: with ``held``, a TCP held off its setpoint that ended at or below this
    height [m] went deep enough not to have failed."""
    candidates: list[tuple[float, str]] = []
    kind = robot_failure(record, probe_counts=probe_counts)
    if kind:
        t_r = record.failure_time_s
        if t_r is None or not math.isfinite(t_r):
            t_r = record.sim_time_s
        candidates.append((float(t_r), kind))
    skip = _in_phases(np.asarray(record.t, dtype=float), search_phases(record), ez_skip) \
        if ez_skip else None
    t_e = ez_exceedance_time_s(record, threshold_m, skip, test=ez_test)
    if t_e is not None and ez_test == "held" and deep_z_m is not None \
            and final_height_m(record, END_WINDOW_S) <= deep_z_m:
        t_e = None
    if t_e is not None:
        candidates.append((t_e, EZ_FAILURE))
    if not candidates:
        return "", None
    t_fail, what = min(candidates, key=lambda c: c[0])
    return what, t_fail


def _terms(record: TrialRecord, t_end: float | None) -> dict[str, FloatArray]:
    """Per-sample errors over the samples the robot ran (time ≤ ``t_end``), and their times."""
    t = np.asarray(record.t, dtype=float)
    keep = np.ones(t.shape, dtype=bool) if t_end is None else t <= t_end + 1e-12
    x, xd = np.asarray(record.x_pos)[keep], np.asarray(record.xd_pos)[keep]
    q, qd = np.asarray(record.x_quat)[keep], np.asarray(record.xd_quat)[keep]
    f = np.asarray(record.f_hat)[keep]
    return {
        "t": t[keep],
        "xy": np.hypot(xd[:, 0] - x[:, 0], xd[:, 1] - x[:, 1]),
        "z": np.abs(xd[:, 2] - x[:, 2]),
        "psi": np.abs(rotvec_error(q, qd)[:, 2]) if len(q) else np.zeros(0),
        "f_xyz": np.linalg.norm(f[:, :3], axis=1),
        "f_z": f[:, 2],
    }


def insertion_cost(record: TrialRecord, cfg: InsertionCostConfig | None = None, *,
                   home_z_m: float | None = None) -> CostResult:
    """J#2 of one insertion trial (eqs. 2–8), in ``cfg.variant``: ``paper`` as written,
    ``verified`` with the search's probe and time (``InsertionCostConfig``); see the module
    docstring.

    home_z_m: the TCP height the taught insertions ended at (the learned final pose x_f#2)
        [m]; with it, e_z held over ē_z to the end fails the trial only if the TCP ended
        more than ē_z above that height (``InsertionCostConfig.ez_test``).
    """
    cfg = cfg or InsertionCostConfig()
    _check_shapes(record)
    phases = search_phases(record)
    verified = cfg.variant == "verified" and bool(phases)
    deep = None if home_z_m is None else float(home_z_m) + cfg.ez_threshold_m
    failure, t_fail = _failure(record, cfg.ez_threshold_m, probe_counts=cfg.variant == "verified",
                               ez_skip=SEARCH_PRESSING if verified else (), ez_test=cfg.ez_test,
                               deep_z_m=deep)
    err = _terms(record, t_fail)
    t_end = float(record.t[-1]) if t_fail is None else t_fail
    t_search = search_time_before(phases, t_end) if verified else 0.0
    # the verified J#2 reads the errors outside the search's presses, where the setpoint
    # lies under a surface and the arm is compliant on purpose
    keep = ~_in_phases(err["t"], phases, SEARCH_PRESSING) if verified \
        else np.ones(err["t"].shape, dtype=bool)
    terms = {
        "e_xy_m": _max_finite(err["xy"][keep]),
        "e_z_m": _max_finite(err["z"][keep]),
        "e_psi_rad": _max_finite(err["psi"][keep]),
        "e_f_n": _max_finite(err["f_xyz"][keep]),
        "L": 0.0 if t_fail is None else failure_penalty(t_fail - t_search, cfg.subtask_time_s),
    }
    if verified:
        terms["t_search_s"] = t_search
        terms["d_found_m"] = found_distance_m(record)
        terms.update(found_shift(record))  # what stage 1 re-centres from (not scored)
    value = -(cfg.gain_xy * terms["e_xy_m"] / cfg.ref_xy_m
              + cfg.gain_z * terms["e_z_m"] / cfg.ref_z_m
              + cfg.gain_psi * terms["e_psi_rad"] / math.radians(cfg.ref_psi_deg)
              + cfg.gain_f * terms["e_f_n"] / cfg.ref_f_n
              + cfg.gain_penalty * terms["L"]
              + cfg.gain_search * bounded(terms.get("t_search_s", 0.0) / cfg.ref_search_s)
              + cfg.gain_found * bounded(terms.get("d_found_m", 0.0) / cfg.ref_found_m))
    return CostResult(value=float(value), terms=terms, failure=failure, failure_time_s=t_fail)


def _pressing_window(t: FloatArray, f_z: FloatArray, cfg: PushCostConfig) -> FloatArray:
    """f̂_z over the samples e_f#3 is taken on: from the first press with at least the
    reference force, or ``force_window_s`` before the end if that is earlier, to the end of
    what the robot ran (``t``, ``f_z``: those samples; ``PushCostConfig.force_window_s``)."""
    if not t.size:
        return f_z
    start = t[-1] - cfg.force_window_s
    pressed = np.flatnonzero(f_z <= cfg.reference_force_z_n)
    if pressed.size:
        start = min(start, float(t[pressed[0]]))
    return f_z[t >= start - 1e-12]


END_WINDOW_S = 0.1  # a record's final height: the median over its last 100 ms


def final_height_m(record: TrialRecord, window_s: float) -> float:
    """The TCP's height at the end of a record: the median over its last ``window_s`` [m]."""
    t = np.asarray(record.t, dtype=float)
    z = np.asarray(record.x_pos, dtype=float)[:, 2]
    keep = np.isfinite(z) & (t >= t[-1] - window_s - 1e-12)
    return float(np.median(z[keep])) if np.any(keep) else math.nan


def pushing_cost(record: TrialRecord, cfg: PushCostConfig | None = None, *,
                 home_z_m: float | None = None) -> CostResult:
    """J#3 of one pushing trial (eqs. 9–10); see the module docstring.

    e_f = max |f_z^d − f̂_z| with f_z^d = ``cfg.reference_force_z_n`` = −15 N by default:
    f̂ is the force the robot applies, so pressing down with 15 N gives f̂_z = −15 N and e_f = 0.
    home_z_m: the TCP height the taught pushes ended at [m]; with it (and
    ``cfg.home_tolerance_m`` > 0) a push that ends higher than that by more than the
    tolerance is a failure the robot sees (``NOT_HOME_FAILURE``).
    """
    cfg = cfg or PushCostConfig()
    n = _check_shapes(record)
    failure, t_fail = _failure(record, cfg.ez_threshold_m, ez_test=cfg.ez_test)
    if not failure and home_z_m is not None and cfg.home_tolerance_m > 0 and n:
        z_end = final_height_m(record, cfg.home_window_s)
        if not math.isfinite(z_end) or z_end - float(home_z_m) > cfg.home_tolerance_m:
            failure, t_fail = NOT_HOME_FAILURE, float(np.asarray(record.t)[-1])
    err = _terms(record, t_fail)
    f_z = _pressing_window(err["t"], err["f_z"], cfg)
    terms = {
        "e_z_m": _max_finite(err["z"]),
        "e_psi_rad": _max_finite(err["psi"]),
        "e_f_n": _max_finite(np.abs(cfg.reference_force_z_n - f_z)),
        "L": 0.0 if t_fail is None else failure_penalty(t_fail, cfg.subtask_time_s),
    }
    value = -(cfg.gain_z * terms["e_z_m"] / cfg.ref_z_m
              + cfg.gain_psi * terms["e_psi_rad"] / math.radians(cfg.ref_psi_deg)
              + cfg.gain_f * terms["e_f_n"] / cfg.ref_f_n
              + cfg.gain_penalty * terms["L"])
    return CostResult(value=float(value), terms=terms, failure=failure, failure_time_s=t_fail)
