"""The gearbox scene: it compiles, steps cleanly, filters collisions, rejects bad geometry."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from assemblylearn.errors import ConfigError, LayoutError
from assemblylearn.robot.ik import solve_tcp_ik
from assemblylearn.robot.panda import N_JOINTS
from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.seam.plan import SubtaskPlan
from assemblylearn.seam.trajectory import hold
from assemblylearn.sim.simulator import Simulator

PAPER_TOML = Path(__file__).parents[2] / "src/assemblylearn/scenarios/paper.toml"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scene_steps_one_second_without_warnings(paper, seed: int) -> None:
    sim = Simulator(paper.sim_config(), paper.sample_layout(seed))
    p, q = sim.tcp_pose()
    plan = SubtaskPlan(subtask="approach", setpoint=hold(pos=p, quat=q, duration_s=1.0,
                                                         dt_s=sim.dt_s),
                       stiffness=paper.control.stiffness(), goal="reach")
    rec = sim.run_subtask(plan)
    assert rec.succeeded, rec.reason
    assert rec.sim_time_s == pytest.approx(1.0)
    assert all(w.number == 0 for w in sim.data.warning)
    assert np.max(np.linalg.norm(rec.x_pos - p, axis=1)) < 1e-3  # holds its pose


def _seat(sim: Simulator, dpsi_rad: float = 0.0) -> None:
    """Put the arm (kinematically) at the seated pose, turned by dpsi about the shaft."""
    pos, quat = sim.shaft_top_pose(height_m=-sim.cfg.scene.shaft.length_m, dpsi_rad=dpsi_rad)
    res = solve_tcp_ik(sim.model, pos, quat)
    assert res.converged
    sim.data.qpos[:N_JOINTS] = res.q_rad
    mujoco.mj_forward(sim.model, sim.data)


def _contact_pairs(sim: Simulator) -> set[tuple[str, str]]:
    m, d = sim.model, sim.data
    out = set()
    for c in d.contact[: d.ncon]:
        a, b = m.geom(c.geom1).name, m.geom(c.geom2).name
        out.add(tuple(sorted((a.rstrip("0123456789"), b.rstrip("0123456789")))))
    return out


def test_teeth_in_phase_fit_and_out_of_phase_collide(paper) -> None:
    """Golden check of the tooth-phase convention shared by scene builder and monitor."""
    pitch = paper.scene.gear.pitch_angle_rad
    lay = Layout(x_m=0.5, y_m=0.0, psi_rad=0.0, tooth_phase_rad=0.0)
    sim = Simulator(paper.sim_config(), lay)
    _seat(sim)
    teeth = [c for c in sim.data.contact[: sim.data.ncon]
             if "tooth" in sim.model.geom(c.geom1).name]
    assert all(c.dist > -1e-5 for c in teeth)  # in mesh: no tooth interpenetrates
    sim_half = Simulator(paper.sim_config(), Layout(x_m=0.5, y_m=0.0, tooth_phase_rad=pitch / 2))
    _seat(sim_half)
    deep = [c.dist for c in sim_half.data.contact[: sim_half.data.ncon]
            if "tooth" in sim_half.model.geom(c.geom1).name]
    assert deep and min(deep) < -1e-3  # tip on tip: the teeth would overlap by millimetres


def test_a_seated_gear_touches_only_shaft_shoulder_and_teeth(paper) -> None:
    sim = Simulator(paper.sim_config(), Layout(x_m=0.5, y_m=0.0, tooth_phase_rad=0.1))
    _seat(sim)
    hub = ("hole_wall", "hole_base", "hole_chamfer")
    for a, b in _contact_pairs(sim):
        if (a, b) == ("fixed_tooth", "gear_tooth"):
            continue
        hub_side = [n for n in (a, b) if n.startswith(hub)]
        other = ({a, b} - set(hub_side))
        assert hub_side and other <= {"shaft_body", "shaft_tip", "shoulder"}, (a, b)


def _write(tmp_path: Path, old: str, new: str) -> Path:
    text = PAPER_TOML.read_text()
    assert old in text
    p = tmp_path / "scenario.toml"
    p.write_text(text.replace(old, new))
    return p


def test_unknown_key_names_the_field(tmp_path: Path) -> None:
    p = _write(tmp_path, "hole_chamfer_m = 0.001", "hole_chamfer_m = 0.001\nhole_chamfr_mm = 1")
    with pytest.raises(ConfigError, match=r"scene\.gear\.hole_chamfr_mm") as exc:
        load_scenario(p)
    assert str(p) in str(exc.value)


def test_negative_clearance_is_refused(tmp_path: Path) -> None:
    p = _write(tmp_path, "hole_clearance_m = 0.0003", "hole_clearance_m = -0.0001")
    with pytest.raises(ConfigError, match=r"hole_clearance_m.*-0.0001"):
        load_scenario(p)


def test_clearance_that_no_longer_fits_the_shaft_is_refused(tmp_path: Path) -> None:
    p = _write(tmp_path, "hole_clearance_m = 0.0003", "hole_clearance_m = 0.005")
    with pytest.raises(ConfigError, match=r"hole_clearance_m = 0.005 no longer fits"):
        load_scenario(p)


def test_wrong_type_names_the_field(tmp_path: Path) -> None:
    p = _write(tmp_path, "n_teeth = 30", 'n_teeth = "thirty"')
    with pytest.raises(ConfigError, match=r"scene\.gear\.n_teeth"):
        load_scenario(p)


def test_layout_out_of_reach_is_refused(paper) -> None:
    with pytest.raises(LayoutError, match=r"x_m=1\.200.*out of the arm's reach"):
        Simulator(paper.sim_config(), Layout(x_m=1.2, y_m=0.0))


def test_layout_sampling_spans_the_papers_box(paper) -> None:
    lays = [paper.sample_layout(s) for s in range(200)]
    dx = np.array([la.x_m - paper.layout.nominal_x_m for la in lays])
    dpsi = np.degrees([la.psi_rad for la in lays])
    assert np.all(np.abs(dx) <= 0.030) and dx.max() > 0.025 and dx.min() < -0.025
    assert np.all(np.abs(dpsi) <= 3.0) and dpsi.max() > 2.5
    assert paper.sample_layout(7) == paper.sample_layout(7)  # seeded
    phases = np.array([la.tooth_phase_rad for la in lays])
    assert np.all(np.abs(phases) <= paper.scene.gear.pitch_angle_rad / 2)
    assert math.isclose(np.std(dx), 0.06 / math.sqrt(12), rel_tol=0.15)  # uniform


def test_unknown_tooth_model_names_the_field_and_the_choices(tmp_path: Path) -> None:
    p = _write(tmp_path, 'tooth_model = "pin"', 'tooth_model = "involute"')
    with pytest.raises(ConfigError, match=r"tooth_model must be one of prism, pin, got 'involute'"):
        load_scenario(p)


@pytest.mark.slow
@pytest.mark.parametrize("tooth_model", ["pin", "prism"])
def test_both_tooth_models_seat_and_mesh_a_centred_gear(paper, tooth_model: str) -> None:
    from assemblylearn.sim.scripted import run_scripted_trial

    sc = paper.with_tooth_model(tooth_model)
    sim = Simulator(sc.sim_config(), sc.sample_layout(1))
    names = {sim.model.geom(i).name.rstrip("0123456789"): int(sim.model.geom_type[i])
             for i in range(sim.model.ngeom)}
    if tooth_model == "pin":
        assert names["gear_tooth"] == mujoco.mjtGeom.mjGEOM_CYLINDER
        assert names["fixed_tooth"] == mujoco.mjtGeom.mjGEOM_CAPSULE
    else:
        assert names["gear_tooth"] == names["fixed_tooth"] == mujoco.mjtGeom.mjGEOM_MESH
    summary, _ = run_scripted_trial(sim, sc.trial)
    assert summary["seated"] and summary["meshed"], summary["reason"]
