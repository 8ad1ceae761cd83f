"""Finding the shaft by touch: a guarded descent, a contact classification, a spiral search
while pressing lightly, and an engagement probe — the insertion a skilled integrator would
program for a part that is not where it was taught.

Everything here decides from what the robot measures of itself (its TCP pose, its
setpoint, the force estimate f̂ = K (x_d − x), time) and from the backend's stop
conditions (``SubtaskPlan.stop``, checked every tick by the 1 kHz loop); never from a
simulator's state or monitors. The insertion becomes a sequence of plans on the same
backend, returned as one ``TrialRecord`` (their samples joined, ``summary["search"]``
saying what happened):

1. **descent**: the learned insertion (shifted as optimized), stopped by contact: the
   robot pressing down with ``contact_force_n``.
2. **classification** of the stop height against the learned insertion: the taught
   insertion ends ``expected_engagement_m`` below the shaft's top, so the top is expected
   at z_f + that. A stop within ``top_band_m`` above it, or anywhere between it and the
   insertion's end, is *on the shaft* (its top, or the hole's mouth); a stop higher is
   *above* (something else under the gear: a failure); no stop means the gear went down
   to the insertion's end: engaged, or beside the shaft — the probe tells.
3. **spiral** (on the shaft): an Archimedean spiral r = p θ / 2π around the stop point at
   constant path speed, pressing with ``press_n``. Where the TCP sinks ``mouth_m`` (the
   tip in the hole's mouth) a compliant ψ sweep there, pressing with at least ``press_n``
   down to the drop, so that the chamfers centre and turn the gear; the spiral resumes if
   the mouth was empty. It ends when the TCP drops ``drop_m`` below the stop height (the
   hole has taken the shaft's tip), or when it reaches ``radius_m`` (the search gives up:
   a failure the robot sees).
4. **finish**: down to the insertion's end from where the hole took the tip.
5. **probe**: ±``probe_m`` in x and in y from the insertion's end. On the shaft each is
   blocked within the clearance; beside it, some are free. A free probe is a failure the
   robot sees (``FailureKind.NOT_ENGAGED``), and the descent then goes on beside the shaft
   to say where it stops (a lower surface, or nothing within ``lower_depth_m``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from assemblylearn.scenario.search import SearchConfig, SearchParameters
from assemblylearn.seam.backend import Backend
from assemblylearn.seam.plan import StopCondition, SubtaskPlan
from assemblylearn.seam.record import STOPPED_KEY, FailureKind, SimTruth, TrialRecord
from assemblylearn.seam.rotations import rotvec_error
from assemblylearn.seam.trajectory import (
    SetpointTrajectory,
    hold,
    min_jerk,
    move_duration_s,
    with_psi_wiggle,
)
from assemblylearn.skill.account import SUMMARY_KEY, SearchAccount

FloatArray = NDArray[np.float64]


@dataclass
class _Segments:
    """The plans run so far, joined into one record at the end; a segment of n samples
    lasts n control periods, the next starts one period after its last sample."""

    dt_s: float
    records: list[TrialRecord] = field(default_factory=list)
    phases: list[dict[str, Any]] = field(default_factory=list)
    starts: list[float] = field(default_factory=list)
    t_end: float = 0.0

    def run(self, backend: Backend, name: str, plan: SubtaskPlan) -> TrialRecord:
        rec = backend.run_subtask(plan)
        span = float(rec.t[-1] - rec.t[0]) if rec.t.size else 0.0
        self.records.append(rec)
        self.starts.append(self.t_end)
        self.phases.append({"phase": name, "t0_s": round(self.t_end, 4),
                            "t1_s": round(self.t_end + span, 4),
                            "stopped": rec.stop is not None})
        self.t_end += span + self.dt_s if rec.t.size else 0.0
        return rec

    @property
    def last(self) -> TrialRecord:
        return self.records[-1]


def spiral(*, centre: FloatArray, z_m: float, quat: FloatArray, p: SearchParameters,
           cfg: SearchConfig, dt_s: float) -> SetpointTrajectory:
    """The search setpoint: an Archimedean spiral r = p θ / 2π around ``centre`` at height
    ``z_m`` at path speed v (ramped up over ``spiral_ramp_s``); it ends where r reaches
    ``radius_m``. Arc length of that spiral: s(θ) ≈ p θ² / 4π, hence θ(s)."""
    ta = cfg.spiral_ramp_s
    s_total = math.pi * p.radius_m**2 / p.pitch_m
    t_total = s_total / p.speed_m_s + ta / 2
    t = np.arange(0.0, t_total + dt_s, dt_s)
    s = np.where(t < ta, p.speed_m_s * t**2 / (2 * ta), p.speed_m_s * (t - ta / 2))
    theta = np.sqrt(4 * math.pi * s / p.pitch_m)
    r = np.minimum(p.pitch_m * theta / (2 * math.pi), p.radius_m)
    pos = np.column_stack([centre[0] + r * np.cos(theta), centre[1] + r * np.sin(theta),
                           np.full(t.size, z_m)])
    return SetpointTrajectory.from_samples(pos, np.tile(quat, (t.size, 1)), dt_s)


def psi_sweep(*, pos: FloatArray, quat: FloatArray, amplitude_rad: float, duration_s: float,
              dt_s: float) -> SetpointTrajectory:
    """A held position with ψ(t) = ψ₀ + A sin(2π t / duration): one full sweep."""
    hold_sp = hold(pos=pos, quat=quat, duration_s=duration_s, dt_s=dt_s)
    return with_psi_wiggle(hold_sp, amplitude_rad=amplitude_rad,
                           omega_rad_s=2 * math.pi / duration_s)


def _move(pos0: FloatArray, quat0: FloatArray, pos1: FloatArray, quat1: FloatArray,
          speed_m_s: float, dt_s: float, hold_s: float = 0.1) -> SetpointTrajectory:
    dist = float(np.linalg.norm(np.asarray(pos1) - np.asarray(pos0)))
    return min_jerk(pos0=pos0, quat0=quat0, pos1=pos1, quat1=quat1,
                    duration_s=move_duration_s(dist, speed_m_s), dt_s=dt_s, hold_s=hold_s)


def _plan(base: SubtaskPlan, setpoint: SetpointTrajectory, *, goal: str = "reach",
          stop: StopCondition | None = None) -> SubtaskPlan:
    return replace(base, setpoint=setpoint, goal=goal, stop=stop,
                   engagement_m=base.engagement_m if goal == "engage" else 0.0)


def _pose(backend: Backend) -> tuple[FloatArray, FloatArray]:
    pos, quat = backend.tcp_pose()
    return np.asarray(pos, dtype=float), np.asarray(quat, dtype=float)


def run_search_insertion(plan: SubtaskPlan, backend: Backend, *, cfg: SearchConfig,
                         params: SearchParameters | None = None) -> TrialRecord:
    """The insertion ``plan`` (the learned, shifted setpoint with its gains and goal) run as
    a search; see the module docstring. Returns one record of all its phases."""
    p = params or cfg.defaults
    dt = plan.setpoint.dt_s
    z_f = float(plan.setpoint.pos[-1, 2])
    z_top = z_f + cfg.expected_engagement_m
    seg = _Segments(dt_s=dt)
    soft = plan.stiffness.copy()
    soft[2] = p.press_n / cfg.press_depth_m
    pressing = replace(plan, stiffness=soft)
    acct = SearchAccount(expected_top_z_m=z_top,
                         planned_xy_m=[float(v) for v in plan.setpoint.pos[-1, :2]])

    def finish(status: str = "success", kind: FailureKind | None = None,
               reason: str = "") -> TrialRecord:
        if seg.last.succeeded and status == "success":
            # a last short hold carries the plan's goal: the backend's own check at the end
            seg.run(backend, "hold", _plan(plan, hold(
                pos=seg.last.xd_pos[-1], quat=seg.last.xd_quat[-1], duration_s=0.05, dt_s=dt),
                goal=plan.goal))
        return _joined(plan, seg, acct, status=status, kind=kind, reason=reason)

    contact = cfg.contact_stop
    descent = seg.run(backend, "descent", _plan(plan, plan.setpoint, stop=contact))
    if not descent.succeeded:
        return finish()
    if descent.stop is not None:
        z_stop = float(_pose(backend)[0][2])
        acct.stop_height_m = z_stop - z_top
        if z_stop > z_top + cfg.top_band_m:
            acct.contact = "above"
            return finish("failed", FailureKind.SEARCH,
                          f"search: the descent stopped {1000 * (z_stop - z_top):.1f} mm above "
                          "the shaft's expected top: something else is under the gear")
        acct.contact = "shaft top"
        t0 = seg.t_end
        verdict = _search_on_top(plan, pressing, backend, seg, acct, cfg, p, z_stop)
        acct.search_time_s = seg.t_end - t0
        if verdict is not None:
            return finish(*verdict)
    else:
        acct.contact = "none"
        engaged = _probe(plan, backend, seg, acct, cfg, p)
        if engaged is None or engaged:
            return finish()
    if not seg.last.succeeded or acct.engaged:
        return finish()
    # beside the shaft: go on down to say where the gear stops
    pos, _ = _pose(backend)
    start, q0 = seg.last.xd_pos[-1], seg.last.xd_quat[-1]
    below = seg.run(backend, "descent beside", _plan(plan, _move(
        start, q0, np.array([pos[0], pos[1], z_top - cfg.lower_depth_m]), q0,
        cfg.descent_speed_m_s, dt), stop=contact))
    where = "no contact"
    if below.succeeded and below.stop is not None:
        z = float(below.x_pos[-1, 2])
        acct.lower_surface_m = z - z_top
        where = f"a lower surface {1000 * (z_top - z):.1f} mm below the shaft's expected top"
        acct.contact = "lower surface" if acct.contact == "none" else acct.contact
    elif below.succeeded:
        where = (f"nothing within {1000 * cfg.lower_depth_m:.0f} mm below the shaft's "
                 "expected top")
    moved = max(acct.probe_moved_m or [0.0])
    return finish("failed", FailureKind.NOT_ENGAGED,
                  f"not engaged: the probe moved {1000 * moved:.1f} mm (more than "
                  f"{1000 * cfg.probe_free_m:.1f} mm) and the gear, lowered beside, met {where}")


def _search_on_top(plan: SubtaskPlan, pressing: SubtaskPlan, backend: Backend, seg: _Segments,
                   acct: SearchAccount, cfg: SearchConfig, p: SearchParameters,
                   z_stop: float) -> tuple[str, FailureKind, str] | None:
    """Spiral → ψ sweep in the mouth → finish → probe, re-centring after a fall off the
    shaft's top. Returns a failure verdict, or None (engaged, or a segment's own failure,
    or a probe that found the gear free after every re-centre)."""
    dt = plan.setpoint.dt_s
    z_f = float(plan.setpoint.pos[-1, 2])
    quat_f = plan.setpoint.quat[-1]
    centre = _pose(backend)[0][:2]
    sp_quat = seg.last.xd_quat[-1]
    k_mouth = pressing.stiffness.copy()
    k_mouth[:2] = cfg.mouth_stiffness_xy_n_per_m
    k_mouth[5] = cfg.mouth_stiffness_psi_nm_per_rad
    mouth = replace(pressing, stiffness=k_mouth)
    # the top's height: the highest stop (a descent may stop in the hole's mouth, lower)
    z_ref = z_stop

    def sweep_here() -> bool | None:
        """Compliant ψ sweep where the gear is, pressing: True if it dropped."""
        pos, _ = _pose(backend)
        # press_depth below the drop, not below the top: a gear sunk into the mouth, down
        # to where the hole takes the tip, still presses with press_n, which the chamfers
        # turn into the lateral push that centres it against the arm's friction (~1 N at
        # the TCP). Pressing from the top's height, a 2.5 N press sunk 1.9-2.3 mm kept
        # 1.3-1.5 N, and its chamfers' ~1 N left the gear 1 mm off the axis.
        at = np.array([pos[0], pos[1], z_ref - cfg.drop_m - cfg.press_depth_m])
        rec = seg.run(backend, "sweep", _plan(mouth, min_jerk(
            pos0=seg.last.xd_pos[-1], quat0=seg.last.xd_quat[-1], pos1=at, quat1=sp_quat,
            duration_s=0.1, dt_s=dt).then(psi_sweep(
                pos=at, quat=sp_quat, amplitude_rad=p.psi_sweep_rad, duration_s=cfg.sweep_s,
                dt_s=dt)), stop=StopCondition(below_z_m=z_ref - cfg.drop_m)))
        if not rec.succeeded:
            return None
        return rec.stop is not None

    recentres = 0
    while True:
        # a touch: first sweep where it stopped (the tip may be in the mouth already)
        dropped = sweep_here()
        if dropped is None:
            return None
        path = spiral(centre=centre, z_m=z_ref - cfg.press_depth_m, quat=sp_quat, p=p,
                      cfg=cfg, dt_s=dt)
        k0 = 0
        acct.paths_xy_m.append({"centre": [float(centre[0]), float(centre[1])], "xy": []})
        while not dropped:  # the spiral, resumed after a sweep that found the mouth empty
            rest = SetpointTrajectory(dt_s=dt, pos=path.pos[k0:], quat=path.quat[k0:],
                                      vel=path.vel[k0:], acc=path.acc[k0:]) \
                if path.n_samples - k0 >= 2 else hold(pos=path.pos[-1], quat=path.quat[-1],
                                                      duration_s=dt, dt_s=dt)
            lead = min_jerk(pos0=seg.last.xd_pos[-1], quat0=seg.last.xd_quat[-1],
                            pos1=rest.pos[0], quat1=rest.quat[0], duration_s=0.2, dt_s=dt)
            n_lead = lead.n_samples - 1
            # the spiral first leaves the mouth it found empty (a capture diameter)
            away_s = 2 * cfg.capture_radius_m / p.speed_m_s
            rec = seg.run(backend, "spiral", _plan(pressing, lead.then(rest), stop=StopCondition(
                below_z_m=z_ref - cfg.mouth_m, after_s=0.2 + away_s)))
            acct.paths_xy_m[-1]["xy"] += _thin(rec.x_pos[:, :2])
            if not rec.succeeded:
                return None
            if rec.stop is None:
                acct.contact = "shaft top, not found"
                return ("failed", FailureKind.SEARCH,
                        f"search: no hole within {1000 * p.radius_m:.0f} mm of where the "
                        f"descent stopped ({seg.t_end:.1f} s into the insertion)")
            # samples of the path it ran (a real arm's rows are ticks, which may repeat)
            k0 += max(0, int(round(float(rec.t[-1]) / dt)) + 1 - n_lead)
            # the tip in the hole's mouth (or the gear tipping off the edge): sweep there
            dropped = sweep_here()
            if dropped is None:
                return None
        # it dropped: down to the insertion's end, then probe
        pos, _ = _pose(backend)
        fell_at = pos[:2].copy()
        down = seg.run(backend, "finish", _plan(plan, _move(
            seg.last.xd_pos[-1], seg.last.xd_quat[-1], np.array([pos[0], pos[1], z_f]), quat_f,
            cfg.descent_speed_m_s, dt)))
        if not down.succeeded:
            return None
        engaged = _probe(plan, backend, seg, acct, cfg, p)
        if engaged is None or engaged:
            return None
        # it fell off the top's edge: the shaft lies fall_radius − r from the centre, on
        # the side opposite to where it fell
        acct.falls += 1
        acct.fell_at_xy_m.append([float(fell_at[0]), float(fell_at[1])])
        if recentres >= cfg.recentres:
            return None
        recentres += 1
        away = centre - fell_at
        r = float(np.linalg.norm(away))
        if r < 1e-6:
            return None
        centre = centre + (cfg.fall_radius_m - r) * away / r
        pos, _ = _pose(backend)
        q0 = seg.last.xd_quat[-1]
        up = np.array([pos[0], pos[1], z_ref + cfg.lift_m])
        over = np.array([centre[0], centre[1], z_ref + cfg.lift_m])
        lift = seg.run(backend, "re-centre", _plan(plan, _move(
            seg.last.xd_pos[-1], q0, up, q0, cfg.descent_speed_m_s, dt, hold_s=0.0).then(
            _move(up, q0, over, sp_quat, 2 * p.speed_m_s, dt))))
        if not lift.succeeded:
            return None
        again = seg.run(backend, "descent", _plan(plan, _move(
            over, sp_quat, np.array([centre[0], centre[1], z_f]), sp_quat, cfg.descent_speed_m_s, dt),
            stop=cfg.contact_stop))
        if not again.succeeded:
            return None
        if again.stop is None:  # straight onto the shaft
            _probe(plan, backend, seg, acct, cfg, p)
            return None
        z_ref = max(z_ref, float(_pose(backend)[0][2]))


def _probe(plan: SubtaskPlan, backend: Backend, seg: _Segments, acct: SearchAccount,
           cfg: SearchConfig, p: SearchParameters) -> bool | None:
    """±probe_m in x and y from where the gear is. True: blocked every way (engaged);
    False: free; None: a probe move failed."""
    dt = plan.setpoint.dt_s
    k = plan.stiffness.copy()
    k[:2] = cfg.probe_stiffness_n_per_m
    probing = replace(plan, stiffness=k)
    amplitude = max(p.probe_m, 2 * cfg.probe_free_m)  # a tuned probe never shrinks below
    pos, quat = _pose(backend)
    centre = np.array([pos[0], pos[1], seg.last.xd_pos[-1, 2]])
    q0 = seg.last.xd_quat[-1]
    moved: list[float] = []
    directions = ((1, 0), (-1, 0), (0, 1), (0, -1))
    for i, (ux, uy) in enumerate(directions):
        out = centre + amplitude * np.array([ux, uy, 0.0])
        sp = min_jerk(pos0=seg.last.xd_pos[-1] if i == 0 else centre, quat0=q0, pos1=out,
                      quat1=q0, duration_s=cfg.probe_s, dt_s=dt, hold_s=0.05).then(
            min_jerk(pos0=out, quat0=q0, pos1=centre, quat1=q0, duration_s=cfg.probe_s,
                     dt_s=dt, hold_s=0.02))
        rec = seg.run(backend, "probe", _plan(probing, sp))
        d = (rec.x_pos[:, :2] - centre[:2]) @ np.array([ux, uy], dtype=float)
        moved.append(float(np.max(d)) if d.size else 0.0)
        if not rec.succeeded:
            acct.probe_moved_m = moved
            return None
    acct.probe_moved_m = moved
    acct.probe_end_s = seg.t_end
    acct.engaged = max(moved) <= cfg.probe_free_m
    if acct.engaged:  # on the shaft: its axis is where the gear is, within the clearance
        acct.found_xy_m = [float(centre[0]), float(centre[1])]
        acct.found_dpsi_rad = float(rotvec_error(quat, plan.setpoint.quat[-1])[2])
    return bool(acct.engaged)


def _thin(xy: FloatArray, step: int = 20) -> list[list[float]]:
    return [[round(float(a), 5), round(float(b), 5)] for a, b in xy[::step]]


def _joined(plan: SubtaskPlan, seg: _Segments, acct: SearchAccount, *, status: str,
            kind: FailureKind | None, reason: str) -> TrialRecord:
    """One record of the segments; a failed segment's failure, else the search's verdict,
    else the last segment's (the backend's goal check)."""
    recs = seg.records
    offsets = seg.starts
    t = np.concatenate([r.t - r.t[0] + o for r, o in zip(recs, offsets, strict=True)])
    cat = {name: np.concatenate([getattr(r, name) for r in recs]) for name in
           ("x_pos", "x_quat", "xd_pos", "xd_quat", "f_hat", "tau", "q", "dq")}
    last = recs[-1]
    bad = next((i for i, r in enumerate(recs) if not r.succeeded), None)
    failure_time = None
    if bad is not None:
        r = recs[bad]
        status, kind, reason = r.status, r.failure_kind, r.reason
        failure_time = None if r.failure_time_s is None else \
            r.failure_time_s - float(r.t[0]) + offsets[bad]
    elif status != "success":
        # the search's verdict: a free probe at the probe's end, else where it gave up
        probe_end = t[-1] if acct.probe_end_s is None else acct.probe_end_s
        failure_time = float(probe_end if kind is FailureKind.NOT_ENGAGED else t[-1])
    truth = None
    if all(r.truth is not None for r in recs):
        tr = [r.truth for r in recs]
        truth = SimTruth(**{n: np.concatenate([getattr(x, n) for x in tr]) for n in
                            ("q_scene", "engagement_m", "axis_error_m", "phase_error_rad")},
                         final=dict(last.truth.final) if last.truth else {})
    acct.phases = seg.phases
    summary = dict(last.summary)
    summary.pop(STOPPED_KEY, None)
    summary[SUMMARY_KEY] = acct.to_json()
    return TrialRecord(subtask=plan.subtask, t=t, **cat, status=status, reason=reason,
                       failure_time_s=failure_time, failure_kind=kind, summary=summary,
                       wall_time_s=sum(r.wall_time_s for r in recs), truth=truth)
