"""The seam, proved with a test double: the chained optimization and the execution run on a
small in-memory backend and cell, with the simulator forbidden. The double is a point TCP
that follows its setpoint, except that it cannot go below a "shaft top" unless it is within
2 mm of the "hole" (the insertion's learned final x, y), within 30 mm of which the top
stops it; it exists only here."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

from assemblylearn.config import from_mapping
from assemblylearn.evaluation.execute import execute_skill
from assemblylearn.evaluation.optimize_skill import optimize_subject
from assemblylearn.optimization.config import OptimizationConfig
from assemblylearn.optimization.store import TrialStore
from assemblylearn.seam import rotations
from assemblylearn.seam.backend import Backend, RobotState
from assemblylearn.seam.cell import Verdict
from assemblylearn.seam.plan import DOF_NAMES, SubtaskPlan
from assemblylearn.seam.record import FailureKind, TrialRecord
from assemblylearn.seam.trajectory import min_jerk
from assemblylearn.skill.nominal import NominalSkill, NominalTrajectory
from assemblylearn.skill.skill import Skill

CAPTURE_M = 0.002
TOP_RADIUS_M = 0.03  # the shaft's top around the hole: a gear off by less rests on it


class PointArm:
    """The backend double (see the module docstring)."""

    def __init__(self, hole_xy: np.ndarray, top_z: float) -> None:
        self.hole_xy, self.top_z = hole_xy, top_z
        self.pos, self.quat = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
        self.runs = 0

    def connect(self) -> None:
        pass

    def close(self) -> None:
        pass

    def recover(self) -> None:
        pass

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.pos.copy(), self.quat.copy()

    def read_state(self) -> RobotState:
        return RobotState(q=np.zeros(7), dq=np.zeros(7), tcp_pos=self.pos.copy(),
                          tcp_quat=self.quat.copy())

    def joint_positions(self) -> np.ndarray:
        return np.zeros(7)

    def move_to_pose(self, pos: np.ndarray, quat: np.ndarray, *, duration_s: float = 5.0) -> None:
        self.pos, self.quat = np.array(pos, dtype=float), np.array(quat, dtype=float)

    def move_to_joints(self, q_goal: np.ndarray, duration_s: float = 4.0) -> None:
        raise NotImplementedError("a point has no joints")

    def run_subtask(self, plan: SubtaskPlan) -> TrialRecord:
        self.runs += 1
        sp = plan.setpoint
        x = sp.pos.copy()
        for i in range(len(x)):  # blocked on the top unless over the hole
            r = np.hypot(*(x[i, :2] - self.hole_xy))
            if CAPTURE_M < r < TOP_RADIUS_M and x[i, 2] < self.top_z:
                x[i, 2] = self.top_z
        f_hat = np.zeros((len(x), 6))
        f_hat[:, :3] = plan.stiffness[:3] * (sp.pos - x)
        over = np.flatnonzero(np.linalg.norm(f_hat[:, :3], axis=1) > 40.0)
        n = int(over[0]) + 1 if over.size else len(x)
        self.pos, self.quat = x[n - 1].copy(), sp.quat[n - 1].copy()
        t = np.arange(n) * sp.dt_s
        return TrialRecord(
            subtask=plan.subtask, t=t, x_pos=x[:n], x_quat=sp.quat[:n], xd_pos=sp.pos[:n],
            xd_quat=sp.quat[:n], f_hat=f_hat[:n], tau=np.zeros((n, 7)), q=np.zeros((n, 7)),
            dq=np.zeros((n, 7)), status="failed" if over.size else "success",
            reason="safety stop: estimated force over 40 N" if over.size else "",
            failure_time_s=float(t[-1]) if over.size else None,
            failure_kind=FailureKind.SAFETY_STOP if over.size else None,
            summary={"backend": "point arm"})


class PointCell:
    """Both cells in one: trials restart from a remembered pose; a repetition succeeds when
    its insertion ended over the hole, below the top."""

    name = "point"
    return_time_s = 5.0

    def __init__(self, arm: PointArm) -> None:
        self.arm, self.backend, self.layout = arm, arm, {}

    def prepare(self, start_pos: np.ndarray, start_quat: np.ndarray) -> None:
        self.arm.pos, self.arm.quat = np.array(start_pos), np.array(start_quat)

    def checkpoint(self) -> object:
        return self.arm.tcp_pose()

    def restore(self, token: object) -> None:
        self.arm.pos, self.arm.quat = (np.array(v) for v in token)  # type: ignore[attr-defined]

    def before_push(self, params: dict[str, float]) -> None:
        pass

    def redraw(self, params: dict[str, float], draw: int) -> None:
        pass

    def start_repetition(self, rep: int, start_pos: np.ndarray, start_quat: np.ndarray
                         ) -> tuple[PointArm, dict[str, float]]:
        self.prepare(start_pos, start_quat)
        return self.arm, {}

    def judge(self, records: list[TrialRecord], n_subtasks: int) -> Verdict:
        inserts = [r for r in records if r.subtask == "insert"]
        end = inserts[0].x_pos[-1] if inserts else np.full(3, np.inf)
        ok = (len(records) == n_subtasks and all(r.succeeded for r in records)
              and np.hypot(*(end[:2] - self.arm.hole_xy)) <= CAPTURE_M and end[2] < self.arm.top_z)
        return Verdict(success=True) if ok else Verdict.failed(records[-1],
                                                                kind=FailureKind.GOAL,
                                                                reason="not on the shaft")


def _vertical_skill() -> NominalSkill:
    """Down to 15 cm above (0.5, 0), 3 cm down into the hole, then 1 cm more: a skill
    written by hand, so that nothing here learns or simulates."""
    down = rotations.euler_to_quat_wxyz(np.pi, 0.0, 0.0)
    waypoints = {"approach": (0.30, 0.15), "insert": (0.15, 0.12), "push": (0.12, 0.11)}
    trajs = {}
    for sub, (z0, z1) in waypoints.items():
        sp = min_jerk(pos0=np.array([0.5, 0.0, z0]), quat0=down, pos1=np.array([0.5, 0.0, z1]),
                      quat1=down, duration_s=1.0, dt_s=0.001, hold_s=0.2)
        trajs[sub] = NominalTrajectory(
            subtask=sub, rate_hz=1000.0, t_s=np.arange(sp.n_samples) * 0.001, pos_m=sp.pos,
            quat_wxyz=sp.quat, selected=dict.fromkeys(DOF_NAMES, 0),
            log_likelihood={d: (0.0,) for d in DOF_NAMES}, details={"source": "by hand"})
    return NominalSkill(subject="00", subtasks=trajs)


def test_the_chain_runs_through_the_seam_alone(paper, tmp_path, monkeypatch: pytest.MonkeyPatch
                                               ) -> None:
    import assemblylearn.sim.simulator as simulator

    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("the chain built a Simulator")

    monkeypatch.setattr(simulator.Simulator, "__init__", forbidden)
    nominal = _vertical_skill()
    arm = PointArm(hole_xy=np.array([0.5, 0.0]), top_z=0.13)
    cell = PointCell(arm)
    base = OptimizationConfig(optimizer="random", seed=0)
    cfg = dataclasses.replace(base.with_budgets(8, 4, 6))
    res = optimize_subject(paper, nominal, seed=0, subject=0, cfg=cfg, directory=tmp_path / "opt",
                           cell=cell)
    # the push's 6: 4 searched, its best 2 successes run once more (the confirmation)
    assert [len(res.stages[s].values) for s in ("stage1", "stage2", "push", "confirm")] == \
        [8, 4, 4, 2]
    assert res.trials == 18 and arm.runs > res.trials and res.layout == {}
    # robot time: each trial's own duration (its record's span; every subtask of this skill
    # runs as long) and the arm's return to its start
    from assemblylearn.skill.skill import run_skill

    arm.pos, arm.quat = np.array([0.5, 0.0, 0.30]), rotations.euler_to_quat_wxyz(np.pi, 0, 0)
    span = run_skill(Skill(nominal=nominal), arm, default_stiffness=np.full(6, 2500.0),
                     subtasks=["approach"])[-1].t[-1]
    assert res.robot_time_s == pytest.approx(18 * (span + PointCell.return_time_s), abs=1e-6)
    s1 = res.stages["stage1"]
    # the nominal insertion (trial 0, over the hole) succeeded; what the stage returns did too
    assert not s1.penalized[0] and s1.best_index is not None and not s1.penalized[s1.best_index]
    assert sum(s1.penalized) >= 1  # random trials ±7.5 mm off mostly stopped on the top
    ins = res.parameters["insert"]
    assert np.hypot(ins.dx_m, ins.dy_m) <= CAPTURE_M
    ex = execute_skill(paper, Skill(nominal=nominal, parameters=res.parameters), seed=0,
                       subject=0, reps=2, cell=cell)
    assert ex.successes == 2 and all(r.layout == {} for r in ex.repetitions)


class Verdicts(PointArm):
    """The point arm whose insertion a simulator-like monitor calls failed with ``kind``."""

    def __init__(self, kind: FailureKind, hole_xy: np.ndarray, top_z: float) -> None:
        super().__init__(hole_xy, top_z)
        self.kind = kind

    def run_subtask(self, plan: SubtaskPlan) -> TrialRecord:
        rec = super().run_subtask(plan)
        if plan.subtask == "insert":
            rec = dataclasses.replace(rec, status="failed", reason=f"{self.kind.value}: x",
                                      failure_kind=self.kind)
        return rec


@pytest.mark.parametrize("kind", list(FailureKind))
def test_the_sequence_stops_only_on_what_the_robot_sees(kind: FailureKind) -> None:
    from assemblylearn.skill.skill import run_skill

    arm = Verdicts(kind, np.array([0.5, 0.0]), 0.13)
    arm.pos, arm.quat = np.array([0.5, 0.0, 0.30]), rotations.euler_to_quat_wxyz(np.pi, 0, 0)
    records = run_skill(Skill(nominal=_vertical_skill()), arm,
                        default_stiffness=np.array([2500.0] * 3 + [500.0] * 3))
    ran = [r.subtask for r in records]
    if kind.robot_sees or kind is FailureKind.SIMULATION:
        assert ran == ["approach", "insert"]
    else:  # the simulator's verdict on the true state: recorded, and the push runs
        assert kind is FailureKind.GOAL and ran == ["approach", "insert", "push"]
        assert records[1].failure_kind is FailureKind.GOAL


def _methods(cls: type) -> dict[str, inspect.Signature]:
    return {n: inspect.signature(getattr(cls, n)) for n in dir(cls)
            if not n.startswith("_") and callable(getattr(cls, n))}


def test_every_backend_implements_the_whole_protocol() -> None:
    """The simulator, the arm and the test double: each of the protocol's methods, with
    its parameters by name and kind (mypy checks the types where they are used)."""
    from assemblylearn.franka.backend import FrankaBackend
    from assemblylearn.sim.simulator import Simulator

    wanted = _methods(Backend)
    assert {"connect", "read_state", "run_subtask", "move_to_pose", "move_to_joints",
            "recover", "close"} <= set(wanted)
    for cls in (Simulator, FrankaBackend, PointArm):
        have = _methods(cls)
        for name, sig in wanted.items():
            assert name in have, f"{cls.__name__} lacks {name}"
            got = [(p.name, p.kind) for p in have[name].parameters.values()]
            assert got == [(p.name, p.kind) for p in sig.parameters.values()], \
                f"{cls.__name__}.{name}{have[name]} is not the protocol's {name}{sig}"


class Breaks(PointArm):
    """The point arm whose insertions break as a simulation would on a cell's first draw,
    after the first ``clean`` insertions (the approach and the nominal trial run clean)."""

    def __init__(self, hole_xy: np.ndarray, top_z: float, clean: int) -> None:
        super().__init__(hole_xy, top_z)
        self.draw, self.inserts, self.clean = 0, 0, clean

    def run_subtask(self, plan: SubtaskPlan) -> TrialRecord:
        rec = super().run_subtask(plan)
        if plan.subtask == "insert":
            self.inserts += 1
            if self.inserts > self.clean and self.draw == 0:
                rec = dataclasses.replace(rec, status="failed", failure_kind=FailureKind.SIMULATION,
                                          reason="instability: physics diverged (warning)")
        return rec


class RedrawCell(PointCell):
    def redraw(self, params: dict[str, float], draw: int) -> None:
        self.arm.draw = draw  # type: ignore[attr-defined]

    def restore(self, token: object) -> None:
        super().restore(token)
        self.arm.draw = 0  # type: ignore[attr-defined]


def test_abandoned_insertions_are_run_again_and_the_push_starts_from_the_scored_one(
        paper, tmp_path) -> None:
    """Every insertion after the first breaks on the cell's first draw: each is abandoned,
    run again after a redraw and scored; the push starts from stage 2's best run under the
    draw it was scored under, so it is not skipped for a simulation's trouble."""
    arm = Breaks(np.array([0.5, 0.0]), 0.13, clean=1)
    cfg = OptimizationConfig(optimizer="random", seed=0).with_budgets(4, 3, 3)
    res = optimize_subject(paper, _vertical_skill(), seed=0, subject=0, cfg=cfg,
                           directory=tmp_path / "opt", cell=RedrawCell(arm))
    assert res.stages["stage1"].abandoned == 3 and res.stages["stage2"].abandoned == 3
    assert "push" not in res.skipped and res.stages["push"].values
    assert all(s != "abandoned" for st in res.stages.values() for s in st.statuses)


class FalseAlarms(PointArm):
    """The point arm whose every insertion ends with a reflex that is not there: each
    optimization trial is one the robot saw fail, the nominal one included, and an
    insertion that went into the hole at once (an earlier alarm) scores below ones that
    stopped on the top."""

    def run_subtask(self, plan: SubtaskPlan) -> TrialRecord:
        rec = super().run_subtask(plan)
        if plan.subtask != "insert":
            return rec
        into = np.hypot(*(rec.x_pos[-1, :2] - self.hole_xy)) <= CAPTURE_M
        return dataclasses.replace(rec, status="failed", failure_kind=FailureKind.SAFETY_STOP,
                                   reason="safety stop: a false alarm",
                                   failure_time_s=0.05 if into else float(rec.t[-1]))


def test_a_chain_that_saw_no_success_leaves_the_skill_as_it_was(paper, tmp_path) -> None:
    """Caps 8, 6, 4 and every trial failed: each stage returns its nominal point, not its
    best failure, the push is not run, and the optimized skill is the nominal one."""
    nominal = _vertical_skill()
    cfg = OptimizationConfig(optimizer="random", seed=0).with_budgets(8, 6, 4)
    res = optimize_subject(paper, nominal, seed=0, subject=0, cfg=cfg, directory=tmp_path / "opt",
                           cell=PointCell(FalseAlarms(np.array([0.5, 0.0]), 0.13)))
    for stage in ("stage1", "stage2"):
        s = res.stages[stage]
        assert all(s.penalized) and s.best_index == 0
    s1 = res.stages["stage1"].values
    assert max(s1) > s1[0]  # trials that stopped on the top scored better than the nominal
    assert "push" in res.skipped and "push" not in res.parameters
    ins = res.parameters["insert"]
    assert (ins.dx_m, ins.dy_m, ins.dpsi_rad, ins.dz_final_m) == (0.0, 0.0, 0.0, 0.0)
    plain = PointCell(PointArm(np.array([0.5, 0.0]), 0.13))
    before = execute_skill(paper, Skill(nominal=nominal), seed=0, subject=0, reps=2, cell=plain)
    after = execute_skill(paper, Skill(nominal=nominal, parameters=res.parameters), seed=0,
                          subject=0, reps=2, cell=plain)
    assert after.successes >= before.successes == 2


class StiffPushes(PointArm):
    """The point arm whose pushes at the nominal K_z (over 2000 N/m, outside the push's
    ranges) all succeed while ones inside them succeed only the first time (a lucky tooth
    phase), or (``nominal_fails``) the other way round for the nominal push."""

    def __init__(self, *args: object, nominal_fails: bool = False) -> None:
        super().__init__(*args)  # type: ignore[arg-type]
        self.nominal_fails, self.soft_pushes = nominal_fails, 0

    def run_subtask(self, plan: SubtaskPlan) -> TrialRecord:
        rec = super().run_subtask(plan)
        if plan.subtask != "push" or not rec.succeeded:
            return rec
        stiff = plan.stiffness[2] > 2000.0
        self.soft_pushes += not stiff
        if (self.nominal_fails if stiff else self.soft_pushes > 1):
            return dataclasses.replace(rec, status="failed",
                                       failure_kind=FailureKind.SAFETY_STOP,
                                       reason="safety stop: blocked by the teeth",
                                       failure_time_s=float(rec.t[-1]))
        return rec


@pytest.mark.parametrize("nominal_fails", [False, True])
def test_the_push_keeps_the_nominal_one_unless_a_candidate_did_better(
        paper, tmp_path, nominal_fails: bool) -> None:
    """Caps 8, 6, 4: the push's box excludes the nominal K_z and α, its one success is a
    lucky draw that fails when confirmed; the confirmation runs the nominal push too, and
    the push returns whichever succeeded in the larger share of its runs."""
    base = from_mapping(OptimizationConfig, dict(paper.optimization), source="paper")
    cfg = dataclasses.replace(base, optimizer="random", seed=0).with_budgets(8, 6, 4)
    assert cfg.push.k_z_n_per_m[1] < paper.control.stiffness()[2]  # the box excludes it
    assert cfg.push.confirm_plan(reference=True) == (2, 1, 1)
    arm = StiffPushes(np.array([0.5, 0.0]), 0.13, nominal_fails=nominal_fails)
    res = optimize_subject(paper, _vertical_skill(), seed=0, subject=0, cfg=cfg,
                           directory=tmp_path / "opt", cell=PointCell(arm))
    push = res.stages["push"]
    assert push.penalized == [False, True]  # trial 0 (the nominal in the box) was lucky
    assert res.stages["confirm"].penalized == [True, nominal_fails]
    k_z = res.parameters["push"].stiffness[2]
    k_nominal = float(paper.control.stiffness()[2])
    if nominal_fails:
        assert "push" not in res.nominal_kept and push.best_index == 0
        assert k_z <= cfg.push.k_z_n_per_m[1] and res.parameters["push"].wiggle_amplitude_rad > 0
    else:
        assert "push" in res.nominal_kept and push.best_index is None
        assert k_z == k_nominal and res.parameters["push"].wiggle_amplitude_rad == 0.0
        assert res.parameters["push"].dz_final_m == 0.0


def test_a_twin_runs_first_and_a_stage_that_saw_no_success_still_returns_its_nominal_point(
        paper, tmp_path) -> None:
    """The twin's skill is each insertion stage's trial 0 and the nominal point trial 1;
    when every trial fails, the stage returns trial 1 (what the robot had), not the twin's
    point."""
    from assemblylearn.skill.skill import SubtaskParameters

    nominal = _vertical_skill()
    cfg = OptimizationConfig(optimizer="random", seed=0).with_budgets(4, 3, 3)
    twin = {"insert": SubtaskParameters(dx_m=0.0005, dy_m=-0.0005, dpsi_rad=0.003)}
    res = optimize_subject(paper, nominal, seed=0, subject=0, cfg=cfg, directory=tmp_path / "opt",
                           cell=PointCell(FalseAlarms(np.array([0.5, 0.0]), 0.13)), twin=twin)
    s1 = TrialStore.load(tmp_path / "opt" / "stage1")
    xf = nominal["insert"].final_pose
    assert s1.trials[0].params == pytest.approx({"x_m": xf[0] + 0.0005, "y_m": xf[1] - 0.0005,
                                                 "psi_rad": xf[5] + 0.003})
    assert all(res.stages["stage1"].penalized) and res.stages["stage1"].best_index == 1
    ins = res.parameters["insert"]
    assert (ins.dx_m, ins.dy_m, ins.dpsi_rad, ins.dz_final_m) == (0.0, 0.0, 0.0, 0.0)


def test_a_push_too_short_to_confirm_returns_its_best_success_and_lends_it(
        paper, tmp_path) -> None:
    """A push cap of 3 leaves no room to confirm against the nominal push: the push
    returns its best success (not the nominal push, as if none had succeeded), and lends
    it; a stage 2 that succeeded lends its stiffness."""
    base = from_mapping(OptimizationConfig, dict(paper.optimization), source="paper")
    cfg = dataclasses.replace(base, optimizer="random", seed=0).with_budgets(4, 3, 3)
    assert cfg.push.confirm_plan(reference=True) == (3, 0, 1)
    res = optimize_subject(paper, _vertical_skill(), seed=0, subject=0, cfg=cfg,
                           directory=tmp_path / "opt",
                           cell=PointCell(PointArm(np.array([0.5, 0.0]), 0.13)))
    push = res.stages["push"]
    assert not all(push.penalized) and "push" not in res.nominal_kept
    assert push.best_index is not None and not push.penalized[push.best_index]
    assert res.parameters["push"].stiffness[2] <= cfg.push.k_z_n_per_m[1]
    assert set(res.lends) == {"stage2", "push"}


def test_a_twins_point_that_succeeds_in_each_of_its_runs_is_all_a_stage_runs(
        paper, tmp_path) -> None:
    """``prior_runs = 2``: stage 1 runs the twin's point twice and, both runs succeeding,
    stops there and returns it, its nominal point never run; where a run fails (every
    trial of FalseAlarms' arm is penalized), the stage goes on from its nominal point."""
    from assemblylearn.optimization.config import StopConfig
    from assemblylearn.skill.skill import SubtaskParameters

    nominal = _vertical_skill()
    stop = StopConfig(rule="settled", min_trials=4, patience=3, wait_for_design=False,
                      ei_test=False, prior_runs=2)
    cfg = dataclasses.replace(OptimizationConfig(optimizer="random", seed=0).with_budgets(6, 4, 3),
                              stop=stop)
    twin = {"insert": SubtaskParameters(dx_m=0.0005, dy_m=-0.0005, dpsi_rad=0.003)}
    xf = nominal["insert"].final_pose
    point = {"x_m": xf[0] + 0.0005, "y_m": xf[1] - 0.0005, "psi_rad": xf[5] + 0.003}
    res = optimize_subject(paper, nominal, seed=0, subject=0, cfg=cfg, directory=tmp_path / "ok",
                           cell=PointCell(PointArm(np.array([0.5, 0.0]), 0.13)), twin=twin)
    s1 = res.stages["stage1"]
    trials = TrialStore.load(tmp_path / "ok" / "stage1").trials
    assert [t.params for t in trials] == [pytest.approx(point)] * 2 and s1.penalized == [False] * 2
    assert "each of its 2 runs" in s1.stopped and s1.best_index in (0, 1)
    # stage 2 starts from it: its nominal point is the twin's x, y, ψ
    first2 = TrialStore.load(tmp_path / "ok" / "stage2").trials[0].params
    assert {k: first2[k] for k in point} == pytest.approx(point)
    res = optimize_subject(paper, nominal, seed=0, subject=0, cfg=cfg, directory=tmp_path / "no",
                           cell=PointCell(FalseAlarms(np.array([0.5, 0.0]), 0.13)), twin=twin)
    trials = TrialStore.load(tmp_path / "no" / "stage1").trials
    assert len(trials) == 6 and trials[2].params == pytest.approx(
        {"x_m": xf[0], "y_m": xf[1], "psi_rad": xf[5]})
    assert res.stages["stage1"].best_index == 2  # no success: the nominal point
