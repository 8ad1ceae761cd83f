"""J#2 and J#3 on hand-built trial records, against values computed by hand.

The records have 4 samples at t = 0, 1, 2, 3 s (T#2 = 4 s). Their ground-truth fields
(engagement, axis and phase errors, summary) hold values that would change every result if
a cost read them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from assemblylearn.optimization import (
    InsertionCostConfig,
    PushCostConfig,
    TrialOutcome,
    insertion_cost,
    outcome_from_record,
    pushing_cost,
    robot_failure,
)
from assemblylearn.optimization.cost_config import EZ_TESTS
from assemblylearn.optimization.costs import EZ_FAILURE, NOT_HOME_FAILURE
from assemblylearn.seam.record import FailureKind, SimTruth, TrialRecord
from assemblylearn.seam.rotations import quat_from_rotvec, quat_multiply

TOL = 1e-12
T = np.array([0.0, 1.0, 2.0, 3.0])
TOOL_DOWN = np.array([0.0, 1.0, 0.0, 0.0])  # 180° about x: the gripper points down
DPSI = np.array([0.0, 0.01, -0.03, 0.02])  # measured ψ minus setpoint ψ [rad]
DX = np.array([0.0, 0.001, 0.0, 0.0005])
DY = np.array([0.0, 0.0, 0.002, 0.0])
# e_z(t) stays below the 5 mm threshold
DZ_OK = np.array([0.0, 0.001, 0.003, 0.002])
F_HAT = np.array([[0, 0, 0], [3, 4, 0], [0, 0, -12], [1, 2, 2]], dtype=float)  # norms 0, 5, 12, 3
PSI_REF = math.radians(5.0)


def record(*, dz: np.ndarray = DZ_OK, f_xyz: np.ndarray = F_HAT, status: str = "success",
           reason: str = "", failure_time_s: float | None = None) -> TrialRecord:
    n = len(T)
    xd = np.column_stack([np.zeros(n), np.zeros(n), 0.10 - 0.01 * T])
    x = xd + np.column_stack([DX, DY, dz])
    xd_quat = np.tile(TOOL_DOWN, (n, 1))
    x_quat = quat_multiply(quat_from_rotvec(np.column_stack([np.zeros(n), np.zeros(n), DPSI])), xd_quat)
    f_hat = np.zeros((n, 6))
    f_hat[:, :3] = f_xyz
    f_hat[:, 3:] = 99.0  # torques: no cost term reads them
    return TrialRecord(
        subtask="insert", t=T.copy(), x_pos=x, x_quat=x_quat, xd_pos=xd, xd_quat=xd_quat, f_hat=f_hat,
        tau=np.zeros((n, 7)), q=np.zeros((n, 7)), dq=np.zeros((n, 7)),
        # ground truth that must not matter
        truth=SimTruth(q_scene=np.zeros((n, 2)), engagement_m=np.full(n, 0.5),
                       axis_error_m=np.full(n, 0.5), phase_error_rad=np.full(n, 3.0),
                       final={"seated": True, "meshed": True, "axis_error_m": 0.5}),
        status=status, reason=reason, failure_time_s=failure_time_s,
        failure_kind=FailureKind.of_legacy(status, reason))


# hand computation of the success case: e_xy = 2 mm, e_z = 3 mm, e_ψ = 0.03 rad, e_f = 12 N
SUCCESS_J = -(0.002 / 0.0025 + 0.003 / 0.005 + 0.03 / PSI_REF + 12.0 / 40.0)


def test_success_matches_hand_computation() -> None:
    res = insertion_cost(record())
    assert res.terms["e_xy_m"] == pytest.approx(0.002, abs=TOL)
    assert res.terms["e_z_m"] == pytest.approx(0.003, abs=TOL)
    assert res.terms["e_psi_rad"] == pytest.approx(0.03, abs=TOL)
    assert res.terms["e_f_n"] == pytest.approx(12.0, abs=TOL)
    assert res.terms["L"] == 0.0
    assert res.value == pytest.approx(SUCCESS_J, abs=TOL)
    assert SUCCESS_J == pytest.approx(-2.0437746770784939, abs=1e-12)
    assert not res.penalized and res.failure_time_s is None


def test_gains_and_reference_scales_apply_per_term() -> None:
    cfg = InsertionCostConfig(gain_xy=2.0, gain_z=3.0, gain_psi=0.5, gain_f=0.0, ref_xy_m=0.001,
                              ref_z_m=0.002, ref_psi_deg=1.0, ref_f_n=1.0)
    expected = -(2.0 * 0.002 / 0.001 + 3.0 * 0.003 / 0.002 + 0.5 * 0.03 / math.radians(1.0))
    assert insertion_cost(record(), cfg).value == pytest.approx(expected, abs=TOL)


def test_safety_stop_cuts_the_terms_at_the_failure_and_adds_the_penalty() -> None:
    rec = record(status="failed", reason="safety stop: estimated force 41.0 N above 40 N at t=1.000 s",
                 failure_time_s=1.0)
    res = insertion_cost(rec)
    # samples at t ≤ 1 s only: e_xy = 1 mm, e_z = 1 mm, e_ψ = 0.01 rad, e_f = 5 N
    terms = 0.001 / 0.0025 + 0.001 / 0.005 + 0.01 / PSI_REF + 5.0 / 40.0
    assert res.failure == "safety stop" and res.failure_time_s == 1.0
    assert res.terms["L"] == pytest.approx(math.exp(-1.0 / 4.0), abs=TOL)
    assert res.value == pytest.approx(-(terms + 20.0 * math.exp(-0.25)), abs=TOL)
    assert res.value == pytest.approx(-16.415607218, abs=1e-8)


def test_instability_is_a_failure_at_its_time() -> None:
    rec = record(status="failed", reason="instability: joint 4 speed 2.80 rad/s beyond the Panda's "
                 "2.61 rad/s at t=3.000 s", failure_time_s=3.0)
    res = insertion_cost(rec)
    assert res.failure == "instability"
    assert res.value == pytest.approx(SUCCESS_J - 20.0 * math.exp(-3.0 / 4.0), abs=TOL)


def test_timeout_without_a_time_fails_at_the_last_sample() -> None:
    rec = record(status="failed", reason="timeout: subtask not finished in 4 s", failure_time_s=None)
    res = insertion_cost(rec)
    assert res.failure == "timeout" and res.failure_time_s == 3.0
    assert res.value == pytest.approx(SUCCESS_J - 20.0 * math.exp(-0.75), abs=TOL)


def test_ez_over_threshold_fails_at_the_first_sample_above_it() -> None:
    # a gear resting on the shaft top: the setpoint goes on down, e_z passes 5 mm at t = 2 s;
    # the reason is the simulator's verdict and its failure time (3 s) is not the robot's
    rec = record(dz=np.array([0.0, 0.001, 0.006, 0.009]), status="failed",
                 reason="blocked: gear rests on the shaft top, 4.0 mm off its axis (engagement 0.0 mm)",
                 failure_time_s=3.0)
    res = insertion_cost(rec)
    assert res.failure == EZ_FAILURE and res.failure_time_s == 2.0
    assert res.terms["e_z_m"] == pytest.approx(0.006, abs=TOL)
    terms = 0.002 / 0.0025 + 0.006 / 0.005 + 0.03 / PSI_REF + 12.0 / 40.0
    assert res.value == pytest.approx(-(terms + 20.0 * math.exp(-0.5)), abs=TOL)


def test_a_gear_that_hangs_at_the_mouth_and_slides_on_has_not_failed() -> None:
    # e_z peaks at 6 mm while the gear hangs at the shaft's mouth, then the gear slides on
    # and the TCP ends on its setpoint: the robot was not blocked, only slowed
    hung = record(dz=np.array([0.0, 0.006, 0.001, 0.0]))
    res = insertion_cost(hung)
    assert res.failure == "" and res.terms["L"] == 0.0
    assert res.terms["e_z_m"] == pytest.approx(0.006, abs=TOL)  # the lag still costs
    # eq. 8 as written fails it at its first sample over ē_z
    first = insertion_cost(hung, InsertionCostConfig(ez_test="first"))
    assert first.failure == EZ_FAILURE and first.failure_time_s == 1.0
    # over, back under, then over to the end: it failed when it went over for good
    late = insertion_cost(record(dz=np.array([0.006, 0.001, 0.007, 0.008])))
    assert late.failure == EZ_FAILURE and late.failure_time_s == 2.0
    assert insertion_cost(record(dz=np.array([0.006, 0.001, 0.007, 0.008])),
                          InsertionCostConfig(ez_test="first")).failure_time_s == 0.0
    # the push reads it the same way (its ē_z: 25 mm)
    push = record(dz=np.array([0.0, 0.030, 0.002, 0.001]))
    push.subtask = "push"
    assert pushing_cost(push).failure == ""
    assert pushing_cost(push, PushCostConfig(ez_test="first")).failure == EZ_FAILURE
    with pytest.raises(ValueError, match=r"ez_test: expected one of \['held', 'first'\], got 'max'"):
        InsertionCostConfig(ez_test="max")


def test_a_gear_held_off_a_deeper_setpoint_below_the_taught_depth_has_not_failed() -> None:
    # the setpoint ends at 70 mm, the TCP at 79 mm: e_z 9 mm to the end
    rec = record(dz=np.array([0.0, 0.001, 0.006, 0.009]))
    # the taught insertions ended at 76 mm: the TCP went within ē_z of it, resting engaged
    # on what lies below, with the setpoint deeper than the parts let it go
    deep = insertion_cost(rec, home_z_m=0.076)
    assert deep.failure == "" and deep.terms["e_z_m"] == pytest.approx(0.009, abs=TOL)
    # taught at 70 mm: it stopped 9 mm above, as a gear on the shaft's top does
    assert insertion_cost(rec, home_z_m=0.070).failure == EZ_FAILURE
    # eq. 8 as written knows no taught depth
    assert insertion_cost(rec, InsertionCostConfig(ez_test="first"), home_z_m=0.076).failure \
        == EZ_FAILURE


@pytest.mark.parametrize("reason", [
    "not meshed: teeth 3.1° out of phase",
    "off the shaft: gear beside the shaft, 12.0 mm from its axis and 3.0 mm below its top",
    "blocked by the installed gear's teeth: 9.0 mm above the seat, tooth phase error 5.0°",
])
def test_ground_truth_verdicts_are_invisible_to_the_cost(reason: str) -> None:
    # the robot measured the same as in the successful trial: same J, no penalty
    res = insertion_cost(record(status="failed", reason=reason, failure_time_s=3.0))
    assert not res.penalized
    assert res.value == pytest.approx(SUCCESS_J, abs=TOL)


def test_ez_test_applies_to_a_trial_the_simulator_called_a_success() -> None:
    res = insertion_cost(record(dz=np.array([0.0, 0.0, 0.0, 0.007])))
    assert res.failure == EZ_FAILURE and res.failure_time_s == 3.0
    assert res.terms["L"] == pytest.approx(math.exp(-0.75), abs=TOL)


@pytest.mark.parametrize("t_fail", [0.0, 1.0, 2.0, 3.0])
def test_penalty_is_exp_minus_t_over_T(t_fail: float) -> None:
    rec = record(status="failed", reason=f"safety stop: joint 6 torque saturated at 12 N·m for 50 ms "
                 f"at t={t_fail:.3f} s", failure_time_s=t_fail)
    assert insertion_cost(rec).terms["L"] == pytest.approx(math.exp(-t_fail / 4.0), abs=TOL)


def test_a_later_failure_costs_less_and_T_scales_the_penalty() -> None:
    def penalty_part(t_fail: float, cfg: InsertionCostConfig) -> float:
        rec = record(status="failed", reason="safety stop: x", failure_time_s=t_fail)
        res = insertion_cost(rec, cfg)
        return cfg.gain_penalty * res.terms["L"]

    cfg4, cfg8 = InsertionCostConfig(), InsertionCostConfig(subtask_time_s=8.0)
    assert penalty_part(3.0, cfg4) < penalty_part(1.0, cfg4)
    assert penalty_part(1.0, cfg4) / penalty_part(3.0, cfg4) == pytest.approx(math.exp(0.5), abs=1e-12)
    assert penalty_part(2.0, cfg8) == pytest.approx(20.0 * math.exp(-0.25), abs=TOL)


def test_robot_failure_reads_the_kind_not_the_words() -> None:
    fail = {"status": "failed", "failure_time_s": 1.0}
    assert robot_failure(record(reason="safety stop: y", **fail)) == "safety stop"
    assert robot_failure(record(reason="instability: physics diverged", **fail)) == "instability"
    assert robot_failure(record(reason="timeout: 8 s", **fail)) == "timeout"
    assert robot_failure(record(reason="blocked: on top", **fail)) == ""  # a verdict on truth
    assert robot_failure(record()) == ""
    # the words alone decide nothing: a record whose kind says otherwise is read by its kind
    worded = dataclasses.replace(record(reason="safety stop: y", **fail),
                                 failure_kind=FailureKind.GOAL)
    assert robot_failure(worded) == ""
    assert robot_failure(dataclasses.replace(worded, failure_kind=None)) == ""


def test_records_written_before_kinds_get_theirs_from_their_words() -> None:
    legacy = FailureKind.of_legacy
    assert legacy("failed", "safety stop: estimated force 41 N") is FailureKind.SAFETY_STOP
    assert legacy("failed", "not engaged: the probe moved freely") is FailureKind.NOT_ENGAGED
    assert legacy("failed", "blocked: gear rests on the shaft top") is FailureKind.GOAL
    assert legacy("success", "") is None


# ----------------------------------------------------------------------------- pushing
PUSH_DZ = np.array([0.0, 0.002, 0.010, 0.012])  # below the 25 mm threshold


def push_record(f_z: np.ndarray, **kw: object) -> TrialRecord:
    f = np.zeros((4, 3))
    f[:, 2] = f_z
    rec = record(dz=PUSH_DZ, f_xyz=f, **kw)  # type: ignore[arg-type]
    rec.subtask = "push"
    return rec


def test_pushing_cost_matches_hand_computation() -> None:
    # f̂_z = 0, −10, −15, −20 N: pressing down; f_z^d = −15 N → |f_z^d − f̂_z| = 15, 5, 0, 5.
    # The default window is the last second, t ∈ [2, 3] s: e_f = 5 N.
    res = pushing_cost(push_record(np.array([0.0, -10.0, -15.0, -20.0])))
    assert res.terms["e_f_n"] == pytest.approx(5.0, abs=TOL)
    assert "e_xy_m" not in res.terms
    expected = -(0.012 / 0.025 + 0.03 / PSI_REF + 5.0 / 15.0)
    assert res.value == pytest.approx(expected, abs=TOL)
    assert expected == pytest.approx(-1.1571080104118272, abs=1e-12)


def test_pushing_force_error_is_taken_from_the_first_press_on() -> None:
    # eq. 10 over the whole subtask would give |f_z^d| = 15 N for every push (they all start
    # out of contact); from the first press on, an overshoot to 35 N reads 20 N
    over = pushing_cost(push_record(np.array([0.0, -10.0, -15.0, -35.0])))
    assert over.terms["e_f_n"] == pytest.approx(20.0, abs=TOL)
    # never pressing with 15 N: the last force_window_s (1 s: t ∈ [2, 3]) → 15 − 12 = 3 N
    weak = pushing_cost(push_record(np.array([0.0, -10.0, -12.0, -14.0])))
    assert weak.terms["e_f_n"] == pytest.approx(3.0, abs=TOL)
    wide = pushing_cost(push_record(np.array([0.0, -10.0, -12.0, -14.0])),
                        PushCostConfig(force_window_s=1.5))  # t ∈ [1.5, 3]
    assert wide.terms["e_f_n"] == pytest.approx(3.0, abs=TOL)
    widest = pushing_cost(push_record(np.array([0.0, -10.0, -12.0, -14.0])),
                          PushCostConfig(force_window_s=3.0))  # the whole subtask
    assert widest.terms["e_f_n"] == pytest.approx(15.0, abs=TOL)
    last = pushing_cost(push_record(np.array([0.0, -10.0, -12.0, -14.0])),
                        PushCostConfig(force_window_s=0.0))  # the last sample alone
    assert last.terms["e_f_n"] == pytest.approx(1.0, abs=TOL)
    with pytest.raises(ValueError, match="force_window_s"):
        PushCostConfig(force_window_s=-1.0)


def test_pushing_force_window_ends_at_the_failure() -> None:
    # failed at t = 2 s: the window is t ∈ [1, 2] s, f̂_z = −10, −15 → e_f = 5 N,
    # not the −40 N the record holds after the stop
    rec = push_record(np.array([0.0, -10.0, -15.0, -40.0]), status="failed",
                      reason="safety stop: force", failure_time_s=2.0)
    assert pushing_cost(rec).terms["e_f_n"] == pytest.approx(5.0, abs=TOL)


def test_pushing_force_sign_convention() -> None:
    cfg = PushCostConfig()
    assert cfg.reference_force_z_n == -15.0
    pressing = pushing_cost(push_record(np.full(4, -15.0)))  # the robot presses down with 15 N
    pulling = pushing_cost(push_record(np.full(4, 15.0)))  # ... pulls up with 15 N
    assert pressing.terms["e_f_n"] == pytest.approx(0.0, abs=TOL)
    assert pulling.terms["e_f_n"] == pytest.approx(30.0, abs=TOL)


def test_pushing_failure_uses_T3() -> None:
    rec = push_record(np.full(4, -15.0), status="failed", reason="safety stop: z", failure_time_s=2.0)
    res = pushing_cost(rec)
    assert res.terms["L"] == pytest.approx(math.exp(-2.0 / 8.0), abs=TOL)
    # samples at t ≤ 2 s: e_z = 10 mm
    expected = -(0.010 / 0.025 + 0.03 / PSI_REF + 0.0 + 20.0 * math.exp(-0.25))
    assert res.value == pytest.approx(expected, abs=TOL)


def test_outcome_from_record_keeps_record_status_and_cost() -> None:
    rec = record(status="failed", reason="safety stop: q", failure_time_s=1.0)
    out = outcome_from_record(rec, insertion_cost)
    assert isinstance(out, TrialOutcome)
    assert out.record is rec and out.status == "failed" and out.reason == "safety stop: q"
    assert out.penalized and out.value == pytest.approx(insertion_cost(rec).value, abs=TOL)


def test_a_push_that_ends_short_of_the_taught_height_is_a_failure_the_robot_sees() -> None:
    # the TCP ends at 0.10 − 0.03 + 0.012 = 82 mm (the last sample: the window is 0.1 s)
    rec = push_record(np.full(4, -15.0))
    home = pushing_cost(rec, home_z_m=0.0815)  # 0.5 mm above where the taught pushes ended
    assert home.failure == "" and home.terms["L"] == 0.0
    # 0.8 mm: within the 1 mm the cell calls seated, but taught pushes end up to 0.35 mm
    # above the seat, so the gear may be stuck 1.1 mm above it
    assert pushing_cost(rec, home_z_m=0.0812).failure == NOT_HOME_FAILURE
    short = pushing_cost(rec, home_z_m=0.0805)  # 1.5 mm: stopped short
    assert short.failure == NOT_HOME_FAILURE and short.failure_time_s == 3.0
    assert short.terms["L"] == pytest.approx(math.exp(-3.0 / 8.0), abs=TOL)
    assert short.value == pytest.approx(home.value - 20.0 * math.exp(-3.0 / 8.0), abs=TOL)
    # without the taught height, or with the test off, the paper's J#3 as written
    assert pushing_cost(rec).failure == ""
    assert pushing_cost(rec, PushCostConfig(home_tolerance_m=0.0), home_z_m=0.0805).failure == ""
    # a failure the robot saw earlier keeps its time
    stopped = push_record(np.full(4, -15.0), reason="safety stop: force", status="failed",
                          failure_time_s=1.0)
    res = pushing_cost(stopped, home_z_m=0.0805)
    assert res.failure == "safety stop" and res.failure_time_s == 1.0
    with pytest.raises(ValueError, match="home_tolerance_m"):
        PushCostConfig(home_tolerance_m=-0.001)


def test_costs_read_only_what_the_robot_measured() -> None:
    # the same trial with the simulator's truth poisoned, and without any (a real robot's)
    rec = record()
    blind = dataclasses.replace(rec, truth=None, summary={"backend": "franka"})
    assert insertion_cost(blind) == insertion_cost(rec)
    push = push_record(np.full(4, -15.0))
    assert pushing_cost(dataclasses.replace(push, truth=None), home_z_m=0.0815) == \
        pushing_cost(push, home_z_m=0.0815)


def test_failure_kinds_tell_the_robots_failures_from_the_simulators() -> None:
    from assemblylearn.control import kernel
    from assemblylearn.seam.record import FailureKind
    from assemblylearn.sim.fastloop import reflex_kind

    assert reflex_kind(kernel.FORCE) is reflex_kind(kernel.SATURATION) is FailureKind.SAFETY_STOP
    assert reflex_kind(kernel.SPEED) is reflex_kind(kernel.JUMP) is FailureKind.INSTABILITY
    for code, scene, warned in ((kernel.NONFINITE, False, False), (kernel.JUMP, True, False),
                                (kernel.JUMP, False, True)):
        assert reflex_kind(code, scene_joint=scene, warned=warned) is FailureKind.SIMULATION
    diverged = dataclasses.replace(record(reason="instability: physics diverged", status="failed",
                                          failure_time_s=2.0), failure_kind=FailureKind.SIMULATION)
    res = insertion_cost(diverged)
    assert res.failure == "simulation" and res.failure_time_s == 2.0 and res.penalized
    # the simulator's verdict on the true state is not something the robot sees
    blocked = dataclasses.replace(record(reason="blocked: gear rests on the shaft top",
                                         status="failed"), failure_kind=FailureKind.GOAL)
    assert insertion_cost(blocked).failure == ""


# ------------------------------------------------------------- a search by touch
def searched(*, kind=None, dz: np.ndarray = DZ_OK, found=(0.004, 0.003)) -> TrialRecord:
    """The hand-built record as an insertion that searched: samples 1–2 are its spiral
    (1 s of search), the gear found 5 mm from the planned final setpoint."""
    rec = record(dz=dz, status="failed" if kind else "success",
                 reason=kind.value if kind else "", failure_time_s=3.0 if kind else None)
    info = {"phases": [{"phase": "descent", "t0_s": 0.0, "t1_s": 0.9},
                       {"phase": "spiral", "t0_s": 1.0, "t1_s": 2.0},
                       {"phase": "probe", "t0_s": 2.1, "t1_s": 3.0}],
            "search_time_s": 1.0, "planned_xy_m": [0.0, 0.0]}
    if kind is None:
        info["found_xy_m"] = list(found)
    return dataclasses.replace(rec, failure_kind=kind, summary={"search": info})


def test_verified_j2_adds_the_search_time_and_where_it_found_the_shaft() -> None:
    cfg = InsertionCostConfig(variant="verified")
    res = insertion_cost(searched(), cfg)
    assert not res.penalized
    assert res.terms["t_search_s"] == pytest.approx(1.0)
    assert res.terms["d_found_m"] == pytest.approx(0.005)
    # the four errors leave the spiral (t = 1, 2 s) out: the samples at t = 0 and 3 s
    assert res.terms["e_z_m"] == pytest.approx(0.002)
    assert res.terms["e_xy_m"] == pytest.approx(0.0005) and res.terms["e_f_n"] == 3.0
    b = 1.5 * math.tanh(0.1 / 1.5) + 1.5 * math.tanh(0.5 / 1.5)  # the bounded search terms
    assert res.value == pytest.approx(-(0.0005 / 0.0025 + 0.002 / 0.005 + 0.02 / PSI_REF
                                        + 3.0 / 40.0 + b), abs=TOL)
    # far away the search's terms stay under 1.5 each: a success above any failure
    far = dataclasses.replace(searched(), summary={"search": {
        **searched().summary["search"], "search_time_s": 1.0, "found_xy_m": [0.3, 0.0]}})
    assert insertion_cost(far, cfg).value > -(1 + 1 + 1 + 1 + 3.0)
    # the paper's J#2 of the same trial has neither term
    assert insertion_cost(searched()).value == pytest.approx(SUCCESS_J, abs=TOL)


def test_verified_j2_fails_a_free_probe_and_the_paper_j2_does_not_see_it() -> None:
    from assemblylearn.seam.record import FailureKind

    free = searched(kind=FailureKind.NOT_ENGAGED)
    verified = insertion_cost(free, InsertionCostConfig(variant="verified"))
    assert verified.failure == "not engaged" and verified.failure_time_s == 3.0
    # L on the time outside the search: 3 s less its 1 s of spiral
    assert verified.terms["L"] == pytest.approx(math.exp(-2.0 / 4.0))
    assert insertion_cost(free).failure == ""
    gave_up = insertion_cost(searched(kind=FailureKind.SEARCH))
    assert gave_up.failure == "search"


def test_verified_j2_leaves_the_search_press_out_of_the_ez_test() -> None:
    # 6 mm under the setpoint during the spiral (t = 1, 2 s): pressing on purpose
    pressing = np.array([0.0, 0.006, 0.006, 0.002])
    first = InsertionCostConfig(ez_test="first")
    assert insertion_cost(searched(dz=pressing), first).failure == EZ_FAILURE
    for test in EZ_TESTS:
        res = insertion_cost(searched(dz=pressing),
                             InsertionCostConfig(variant="verified", ez_test=test))
        assert not res.penalized and res.terms["e_z_m"] == pytest.approx(0.002)
    # outside the search the test holds as ever
    late = np.array([0.0, 0.0, 0.0, 0.006])
    assert insertion_cost(searched(dz=late), InsertionCostConfig(variant="verified")).failure \
        == EZ_FAILURE


def test_verified_j2_reads_no_truth() -> None:
    cfg = InsertionCostConfig(variant="verified")
    rec = searched()
    assert insertion_cost(dataclasses.replace(rec, truth=None), cfg) == insertion_cost(rec, cfg)
    with pytest.raises(ValueError, match="variant"):
        InsertionCostConfig(variant="blind")
