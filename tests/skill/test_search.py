"""The search by touch on the simulated cell: real physics, the scripted skill taught at the
nominal layout and executed where the shaft really is (the relocated scenario's problem)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.loader import Scenario, load_scenario
from assemblylearn.scenario.search import SearchConfig, SearchParameters
from assemblylearn.seam.plan import StopCondition, SubtaskPlan
from assemblylearn.seam.record import FailureKind, SimTruth, TrialRecord
from assemblylearn.seam.trajectory import min_jerk
from assemblylearn.sim.scripted import scripted_plans
from assemblylearn.sim.simulator import Simulator
from assemblylearn.skill.nominal import NominalSkill, nominal_from_plans
from assemblylearn.skill.search import spiral
from assemblylearn.skill.skill import Skill, SubtaskParameters, run_skill

NOMINAL = Layout(x_m=0.5, y_m=0.0, psi_rad=0.0, tooth_phase_rad=0.0)
SEARCH = SearchConfig(enabled=True)


@pytest.fixture(scope="module")
def cell(paper: Scenario) -> tuple[Simulator, NominalSkill]:
    """The simulated cell at the nominal layout and the scripted skill taught there."""
    sim = Simulator(paper.sim_config(), NOMINAL)
    return sim, nominal_from_plans(scripted_plans(sim, paper.trial))


def _insert(sc: Scenario, sim: Simulator, nominal: NominalSkill, *, dx_mm: float = 0.0,
            dy_mm: float = 0.0, dpsi_deg: float = 0.0, dz_mm: float = 0.0,
            search: SearchConfig = SEARCH, subtasks: tuple[str, ...] = ("approach", "insert"),
            backend: object | None = None) -> TrialRecord:
    """The skill taught at the shaft, run as if the shaft stood at −offset: the setpoints
    are moved by the offset instead (the robot meets the shaft that far from where it was
    taught)."""
    sim.reset()
    p = SubtaskParameters(dx_m=dx_mm / 1000, dy_m=dy_mm / 1000, dpsi_rad=math.radians(dpsi_deg))
    params = {"approach": p, "insert": dataclasses.replace(p, dz_final_m=dz_mm / 1000),
              "push": p}
    skill = Skill(nominal=nominal, parameters=params, search=search)
    recs = run_skill(skill, backend or sim, default_stiffness=sc.control.stiffness(),
                     subtasks=list(subtasks))
    return recs[-1]


def _search(rec: TrialRecord) -> dict:
    """The search's account in its stored JSON form, checked against the typed one."""
    from assemblylearn.skill.account import SearchAccount

    info = rec.summary["search"]
    assert isinstance(info, dict)
    acct = SearchAccount.of(rec)
    assert acct is not None and acct.to_json() == info
    assert SearchAccount.from_json(acct.to_json()) == acct
    return info


# ------------------------------------------------------------- the stop condition
def test_stop_condition_ends_a_guarded_descent_on_contact(paper, cell) -> None:
    """A descent onto the shaft's top 20 mm off stops where it touches, as a success."""
    sim, _ = cell
    sim.reset()
    top = sim.geometry.shaft_top_z_m
    p0, q0 = sim.shaft_top_pose(height_m=0.03, dx_m=0.02)
    sim.place_tcp(p0, q0)
    down = min_jerk(pos0=p0, quat0=q0, pos1=p0 - [0, 0, 0.04], quat1=q0, duration_s=2.0,
                    dt_s=sim.dt_s)
    rec = sim.run_subtask(SubtaskPlan(subtask="insert", goal="reach", setpoint=down,
                                      stiffness=paper.control.stiffness(),
                                      stop=StopCondition(press_n=3.0)))
    assert rec.succeeded and rec.stop is not None and rec.stop.t_s == rec.summary["stopped_s"]
    assert rec.sim_time_s < 2.0
    assert abs(rec.x_pos[-1, 2] - top) < 0.5e-3
    assert -rec.f_hat[-1, 2] >= 3.0


def test_a_stopped_run_says_how_many_steps_the_physics_took(paper, cell) -> None:
    """The step that meets the stop logs its torque and is not taken: the torques of the
    steps taken, replayed open loop from the same start, give the very same end state
    (``bench sim``'s check), and one more step does not."""
    from assemblylearn.sim import fastloop

    sim, _ = cell
    sim.reset()
    p0, q0 = sim.shaft_top_pose(height_m=0.01, dx_m=0.02)
    sim.place_tcp(p0, q0)
    start = sim.snapshot()
    down = min_jerk(pos0=p0, quat0=q0, pos1=p0 - [0, 0, 0.02], quat1=q0, duration_s=0.6,
                    dt_s=sim.dt_s)
    rec = sim.run_subtask(SubtaskPlan(subtask="insert", goal="reach", setpoint=down,
                                      stiffness=paper.control.stiffness(),
                                      stop=StopCondition(press_n=3.0)))
    end = sim.snapshot()
    assert rec.stop is not None and sim.steps_applied == rec.t.size - 1

    def replayed(n: int) -> np.ndarray:
        sim.restore(start)
        fastloop.replay_steps(sim.model._address, sim.data._address, sim.data.ctrl,
                              np.ascontiguousarray(rec.tau[:n]))
        return sim.snapshot()

    nq, nv = sim.model.nq, sim.model.nv
    physics = slice(1, 1 + nq + nv)  # after the time: qpos, qvel
    assert np.array_equal(replayed(sim.steps_applied)[physics], end[physics])
    assert not np.array_equal(replayed(rec.t.size)[physics], end[physics])


def test_stop_condition_is_checked_alike_by_both_loops(paper) -> None:
    """The compiled loop and the loop on the bindings stop at the same step."""
    results = []
    for compiled in (True, False):
        sim = Simulator(paper.sim_config(), NOMINAL)
        sim.compiled_loop = compiled
        p0, q0 = sim.shaft_top_pose(height_m=0.01, dx_m=0.02)
        sim.place_tcp(p0, q0)
        down = min_jerk(pos0=p0, quat0=q0, pos1=p0 - [0, 0, 0.02], quat1=q0, duration_s=0.6,
                        dt_s=sim.dt_s)
        results.append(sim.run_subtask(SubtaskPlan(
            subtask="insert", goal="reach", setpoint=down, stiffness=paper.control.stiffness(),
            stop=StopCondition(press_n=3.0))))
    fast, ref = results
    assert fast.summary["stopped_s"] == ref.summary["stopped_s"]
    assert np.array_equal(fast.tau, ref.tau)


def test_stop_condition_rejects_nonsense() -> None:
    with pytest.raises(ValueError, match="press_n"):
        StopCondition(press_n=0.0)
    with pytest.raises(ValueError, match="after_s"):
        StopCondition(after_s=-1.0)


# ------------------------------------------------------------- classification
@pytest.mark.slow
@pytest.mark.parametrize("dx_mm", [15.0, 30.0])
def test_descent_stops_on_the_shaft_top(paper, cell, dx_mm: float) -> None:
    """15 and 30 mm off, the guarded descent stops on the shaft's top, at the height the
    learned insertion expects it, and the contact is classified so."""
    sim, nominal = cell
    rec = _insert(paper, sim, nominal, dx_mm=dx_mm, search=dataclasses.replace(
        SEARCH, recentres=0, defaults=SearchParameters(radius_m=0.004)))
    info = _search(rec)
    assert info["phases"][0]["phase"] == "descent" and info["phases"][0]["stopped"]
    assert info["contact"] in ("shaft top", "shaft top, not found")
    assert abs(info["stop_height_m"]) < SEARCH.top_band_m


@pytest.mark.slow
def test_lower_surface_55mm_off(paper, cell) -> None:
    """55 mm off nothing of the shaft is under the gear: the descent runs to the
    insertion's end, the probe is free, and the gear lowered beside it meets a lower surface
    (the installed gear's top, 15 mm below the shaft's, or the housing's, 40 mm)."""
    sim, nominal = cell
    rec = _insert(paper, sim, nominal, dx_mm=-55.0)
    info = _search(rec)
    assert rec.failure_kind is FailureKind.NOT_ENGAGED
    assert info["contact"] == "lower surface"
    depth = -info["lower_surface_m"]
    assert min(abs(depth - 0.015), abs(depth - 0.040)) < 1.5e-3, depth
    assert "lower surface" in rec.reason


@pytest.mark.slow
def test_no_contact_when_lifted_away(paper, cell) -> None:
    """With the insertion's setpoint 60 mm higher than taught, nothing is met: the probe is
    free and nothing lies within the range below."""
    sim, nominal = cell
    rec = _insert(paper, sim, nominal, dz_mm=60.0)
    info = _search(rec)
    assert info["contact"] == "none"
    assert rec.failure_kind is FailureKind.NOT_ENGAGED
    assert "nothing within" in rec.reason


# ------------------------------------------------------------- the search itself
@pytest.mark.slow
def test_spiral_finds_the_shaft_20mm_and_3deg_off_and_seats(paper, cell) -> None:
    """20 mm and 3° from where it was taught, the whole skill (approach, search, push with
    the scripted wiggle) seats and meshes the gear, the search within its time."""
    sim, nominal = cell
    rec = _insert(paper, sim, nominal, dx_mm=14.0, dy_mm=-14.0, dpsi_deg=3.0,
                  subtasks=("approach", "insert", "push"))
    assert rec.subtask == "push" and rec.succeeded, rec.reason
    assert rec.truth is not None and rec.truth.final["seated"] and rec.truth.final["meshed"]


@pytest.mark.slow
@pytest.mark.parametrize("dpsi_deg", [0.0, 2.9])
def test_a_light_slow_search_takes_the_hole_where_it_first_meets_it(paper, cell,
                                                                     dpsi_deg: float) -> None:
    """The lightest press and slowest spiral the relocated scenario lets the optimizer
    choose (2.5 N, 20 mm/s), the smallest ψ sweep (2°), 15 mm off: the gear that sinks into
    the hole's mouth is centred and turned in there, without sliding off the top. (Pressing
    from the top's height, such a gear kept 1.3-1.5 N once sunk 2 mm, stayed 1 mm off the
    axis on the chamfers, and the search fell off the top three times and gave up.)"""
    sim, nominal = cell
    light = dataclasses.replace(SEARCH, defaults=SearchParameters(
        press_n=2.5, speed_m_s=0.02, psi_sweep_rad=math.radians(2.0)))
    rec = _insert(paper, sim, nominal, dx_mm=15.0, dpsi_deg=dpsi_deg, search=light)
    info = _search(rec)
    assert rec.succeeded, rec.reason
    assert info["engaged"] and info["falls"] == 0, info["falls"]
    assert info["search_time_s"] < 20.0


@pytest.mark.slow
def test_search_gives_up_with_a_reason_60mm_away(paper, cell) -> None:
    sim, nominal = cell
    rec = _insert(paper, sim, nominal, dy_mm=60.0)
    assert not rec.succeeded
    assert rec.failure_kind in (FailureKind.NOT_ENGAGED, FailureKind.SEARCH)
    assert rec.reason.startswith(("not engaged", "search"))


@pytest.mark.slow
def test_a_gear_that_slides_off_the_top_searches_again_where_it_fell(paper, cell) -> None:
    """30 mm off along x the spiral first slides off the top's far edge; the gear is
    re-centred from where it fell, and the second spiral finds the hole."""
    sim, nominal = cell
    rec = _insert(paper, sim, nominal, dx_mm=30.0)
    info = _search(rec)
    assert rec.succeeded, rec.reason
    assert info["falls"] >= 1 and info["engaged"]
    assert rec.truth is not None and rec.truth.final["axis_error_m"] < 1e-3


@pytest.mark.slow
def test_shaft_where_taught_costs_under_two_seconds(paper, cell) -> None:
    """Where it was taught, the search adds only the probe: under 2 s."""
    sim, nominal = cell
    plain = _insert(paper, sim, nominal, search=dataclasses.replace(SEARCH, enabled=False))
    searched = _insert(paper, sim, nominal)
    assert plain.succeeded and searched.succeeded
    assert _search(searched)["contact"] == "none" and _search(searched)["engaged"]
    assert searched.sim_time_s - plain.sim_time_s < 2.0


# ------------------------------------------------------------- the probe
@pytest.mark.slow
@pytest.mark.parametrize("seed", [3, 8, 11])
def test_probe_tells_engaged_from_beside(paper, seed: int) -> None:
    """At three layouts of the box, the probe is blocked with the gear on the shaft and
    free with the gear lowered beside it."""
    lay = paper.sample_layout(seed)
    sim = Simulator(paper.sim_config(), lay)
    nominal = nominal_from_plans(scripted_plans(sim, paper.trial))
    on = _insert(paper, sim, nominal)
    assert _search(on)["engaged"] is True and on.succeeded, on.reason
    assert max(_search(on)["probe_moved_m"]) < SEARCH.probe_free_m
    beside = _insert(paper, sim, nominal, dx_mm=50.0)
    assert _search(beside)["engaged"] is False
    assert max(_search(beside)["probe_moved_m"]) > SEARCH.probe_free_m


# ------------------------------------------------------------- only what the robot knows
class _PoisonedTruth:
    """The simulator with its ground truth replaced by lies: NaN monitors, a final state
    that says the opposite. A search that read it would decide differently."""

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.sim.tcp_pose()

    def run_subtask(self, plan: SubtaskPlan) -> TrialRecord:
        rec = self.sim.run_subtask(plan)
        n = rec.t.size
        lie = {k: (not v if isinstance(v, bool) else -1.0) for k, v in
               (rec.truth.final if rec.truth else {}).items()}
        rec.truth = SimTruth(q_scene=np.full((n, 2), np.nan), engagement_m=np.full(n, np.nan),
                             axis_error_m=np.full(n, np.nan),
                             phase_error_rad=np.full(n, np.nan), final=lie)
        return rec


@pytest.mark.slow
def test_search_decides_from_measurements_only(paper, cell) -> None:
    """Run twice, once with the truth poisoned: every decision is the same."""
    sim, nominal = cell
    honest = _insert(paper, sim, nominal, dx_mm=8.0, dy_mm=4.0)
    poisoned = _insert(paper, sim, nominal, dx_mm=8.0, dy_mm=4.0, backend=_PoisonedTruth(sim))
    a, b = _search(honest), _search(poisoned)
    assert a["phases"] == b["phases"] and a["contact"] == b["contact"]
    assert a.get("found_xy_m") == b.get("found_xy_m")
    assert np.array_equal(honest.x_pos, poisoned.x_pos)


# ------------------------------------------------------------- pieces
def test_spiral_covers_the_plane_within_half_a_pitch() -> None:
    """Every point of the disc lies within p/2 (+ a sample's travel) of the spiral."""
    p = SearchParameters(pitch_m=0.004, radius_m=0.02)
    sp = spiral(centre=np.zeros(2), z_m=0.0, quat=np.array([0.0, 1.0, 0.0, 0.0]), p=p,
                cfg=SEARCH, dt_s=0.001)
    rng = np.random.default_rng(0)
    r = 0.018 * np.sqrt(rng.uniform(size=300))
    a = rng.uniform(0, 2 * math.pi, size=300)
    pts = np.column_stack([r * np.cos(a), r * np.sin(a)])
    d = np.min(np.linalg.norm(sp.pos[None, ::5, :2] - pts[:, None, :], axis=2), axis=1)
    assert d.max() <= p.pitch_m / 2 + 0.0005
    speed = np.linalg.norm(sp.vel[len(sp.vel) // 2, :2])
    assert abs(speed - p.speed_m_s) < 0.1 * p.speed_m_s


def test_search_config_checks_its_values() -> None:
    with pytest.raises(ValueError, match=r"press_depth_m > drop_m"):
        SearchConfig(drop_m=0.005)
    with pytest.raises(ValueError, match="twice"):
        SearchConfig(defaults=SearchParameters(probe_m=0.0015))
    with pytest.raises(ValueError, match="unknown"):
        SearchParameters.from_dict({"pitch": 0.004})
    with pytest.raises(ValueError, match="pitch_m"):
        SearchParameters(pitch_m=0.0)


def test_search_parameters_round_trip_in_the_skill() -> None:
    p = SubtaskParameters(dx_m=0.01, search=SearchParameters(pitch_m=0.003, probe_m=0.0025))
    assert SubtaskParameters.from_dict(p.to_dict()) == p
    assert "search" not in SubtaskParameters().to_dict()


def test_relocated_scenario_searches_and_paper_does_not() -> None:
    assert load_scenario("relocated").search.enabled
    assert not load_scenario("paper").search.enabled
    both = load_scenario("paper-search")
    assert both.search.enabled and both.layout == load_scenario("paper").layout


def test_a_scenario_file_states_only_what_differs_from_its_base(tmp_path) -> None:
    from assemblylearn.errors import ConfigError

    f = tmp_path / "mine.toml"
    f.write_text('base = "relocated"\nname = "mine"\n[search]\nrecentres = 0\n')
    sc = load_scenario(f)
    assert sc.name == "mine" and sc.search.enabled and sc.search.recentres == 0
    assert sc.teach_layout == "nominal"  # from the base
    loop = tmp_path / "loop.toml"
    loop.write_text('base = "loop.toml"\n')
    with pytest.raises(ConfigError, match="leads back to itself"):
        load_scenario(loop)
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "relocated"\n[search]\npitch = 1\n')
    with pytest.raises(ConfigError, match=r"search\.pitch"):
        load_scenario(bad)


def test_stage1_searches_the_search_parameters_the_scenario_gives_ranges_for() -> None:
    from assemblylearn.config import from_mapping
    from assemblylearn.optimization.config import OptimizationConfig
    from assemblylearn.optimization.space import insertion_stage1_space

    sc = load_scenario("relocated")
    cfg = from_mapping(OptimizationConfig, sc.optimization)
    space = insertion_stage1_space(x_m=0.5, y_m=0.0, psi_rad=0.0, cfg=cfg.stage1, search=True)
    assert space.names[:3] == ("x_m", "y_m", "psi_rad")
    assert "search_pitch_m" in space.names and "search_psi_sweep_rad" in space.names
    assert space["search_psi_sweep_rad"].high == pytest.approx(math.radians(6.0))
    assert "search_radius_m" not in space.names
    plain = insertion_stage1_space(x_m=0.5, y_m=0.0, psi_rad=0.0, cfg=cfg.stage1)
    assert plain.names == ("x_m", "y_m", "psi_rad")


def test_a_folder_named_like_a_scenario_does_not_hide_it(tmp_path, monkeypatch) -> None:
    (tmp_path / "relocated").mkdir()  # e.g. a run directory
    monkeypatch.chdir(tmp_path)
    assert load_scenario("relocated").name == "relocated"


def test_a_run_made_before_the_search_is_not_resumed_with_it(tmp_path) -> None:
    """A run directory of `relocated` made before the scenario searched (its run.json has
    no "search") is refused by name, not mixed with searching results."""
    import json

    from assemblylearn.errors import RecordError
    from assemblylearn.evaluation.campaign import CampaignConfig, run_campaign
    from assemblylearn.evaluation.rundir import RunDir, run_scenario

    run = tmp_path / "old"
    run.mkdir()
    old = {"scenario": "relocated", "seed": 0, "subjects": 1, "per_subtask": 5, "reps": 1,
           "budgets": [1, 1, 1], "optimizer": "bo", "recommend": "model"}
    (run / "run.json").write_text(json.dumps(old))
    before = (run / "run.json").read_text()
    with pytest.raises(RecordError, match="without the search by touch"):
        run_scenario(RunDir(run))
    with pytest.raises(RecordError, match="belongs to another run"):
        run_campaign(CampaignConfig(scenario="relocated", seed=0, subjects=1, reps=1,
                                    budgets=(1, 1, 1)), run)
    assert (run / "run.json").read_text() == before


def test_the_push_follows_the_shaft_the_search_found() -> None:
    """After a search the push starts where the gear is (x, y, ψ), its shape and heights kept."""
    from assemblylearn.seam import rotations
    from assemblylearn.skill.skill import follow_shaft

    q = rotations.quat_multiply(rotations.euler_to_quat_wxyz(0, 0, 0.1),
                                np.array([0.0, 1.0, 0.0, 0.0]))
    traj = min_jerk(pos0=np.array([0.5, 0.0, 0.2]), quat0=q, pos1=np.array([0.51, 0.0, 0.17]),
                    quat1=q, duration_s=1.0, dt_s=0.001)
    here = np.array([0.53, -0.02, 0.2])
    turned = rotations.quat_multiply(rotations.euler_to_quat_wxyz(0, 0, 0.05), q)
    moved = follow_shaft(traj, here, turned)
    assert np.allclose(moved.pos[0, :2], here[:2]) and np.allclose(moved.pos[:, 2], traj.pos[:, 2])
    psi = rotations.pose6_from_pos_quat(moved.pos, moved.quat)[:, 5]
    assert psi[0] == pytest.approx(0.15, abs=1e-9) and psi[-1] == pytest.approx(0.15, abs=1e-9)
    step = np.linalg.norm(moved.pos[-1] - moved.pos[0])
    assert step == pytest.approx(np.linalg.norm(traj.pos[-1] - traj.pos[0]))
