"""Solids are solid: where a descent stops, what stops it, how deep anything interpenetrates.

Real physics, short horizons: the arm is put above the shaft (IK), then lowered under the
impedance law; the recorded torques are replayed step by step from the same state (MuJoCo
is deterministic) so that every contact of every step can be read.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from assemblylearn.scenario.layout import Layout
from assemblylearn.seam.plan import SubtaskPlan
from assemblylearn.seam.record import TrialRecord
from assemblylearn.seam.trajectory import min_jerk
from assemblylearn.sim.scene import ENTRY_BIT, GEAR_BIT
from assemblylearn.sim.scripted import scripted_plans
from assemblylearn.sim.simulator import Simulator

PENETRATION_MAX_M = 0.0005  # the bound on any pair, any step
REST_TOL_M = 0.0005  # a gear stopped on a surface: its bottom face within this of it
K_Z_DESCENT = 600.0  # [N/m] a guarded descent: 45 mm below the shaft top is 27 N < 40 N
DESCENT_BELOW_TOP_M = 0.045  # 4 mm below the housing's top face
START_ABOVE_TOP_M = 0.01


def _descent(sim: Simulator, dx_m: float, dy_m: float, dpsi_deg: float = 0.0,
             *, stiffness: np.ndarray | None = None) -> tuple[TrialRecord, np.ndarray]:
    """Lower the gear from 10 mm above the shaft top (offset dx, dy, dψ) to 45 mm below it.

    Returns the record and the state it started from (for a replay)."""
    off = {"dx_m": dx_m, "dy_m": dy_m, "dpsi_rad": math.radians(dpsi_deg)}
    p0, q0 = sim.shaft_top_pose(height_m=START_ABOVE_TOP_M, **off)
    p1, _ = sim.shaft_top_pose(height_m=-DESCENT_BELOW_TOP_M, **off)
    sim.place_tcp(p0, q0)
    start = sim.snapshot()
    k = sim.cfg.control.stiffness() if stiffness is None else stiffness
    if stiffness is None:
        k[2] = K_Z_DESCENT
    plan = SubtaskPlan(subtask="insert", goal="reach", stiffness=k,
                       setpoint=min_jerk(pos0=p0, quat0=q0, pos1=p1, quat1=q0, duration_s=1.0,
                                         dt_s=sim.dt_s, hold_s=0.4))
    return sim.run_subtask(plan), start


def _deepest_penetration(sim: Simulator, start: np.ndarray, rec: TrialRecord
                         ) -> tuple[float, str]:
    """Replay ``rec``'s torques from ``start``; the deepest contact of any step [m] and its pair."""
    m, d = sim.model, sim.data
    sim.restore(start)
    deepest, pair = 0.0, ""
    for k in range(rec.t.size):
        d.ctrl[:] = rec.tau[k]
        mujoco.mj_step(m, d)
        for c in d.contact[: d.ncon]:
            if -c.dist > deepest:
                deepest, pair = -c.dist, f"{m.geom(c.geom1).name}/{m.geom(c.geom2).name}"
    assert all(w.number == 0 for w in d.warning), [w.number for w in d.warning]
    return deepest, pair


def _sweep_cases() -> list[tuple[float, float, float]]:
    cases = [(0.0, 0.0, 0.0)]
    for off in (0.005, 0.015, 0.025, 0.035, 0.045, 0.055, 0.060):
        cases += [(off, 0.0, 0.0), (-off, 0.0, 0.0), (0.0, off, 0.0), (0.0, -off, 0.0)]
    cases += [(0.0, 0.0, psi) for psi in (-10.0, -6.0, -3.0, 3.0, 6.0, 10.0)]
    cases += [(0.02, 0.0, 10.0), (-0.02, 0.0, -10.0), (0.0, 0.03, 5.0), (0.0, -0.03, -5.0)]
    cases += [(0.03, 0.03, 0.0), (-0.03, 0.03, 0.0), (0.025, -0.025, 0.0), (-0.04, -0.04, 7.0)]
    return cases


@pytest.fixture(scope="module")
def tilted(paper) -> Simulator:
    """A layout turned by 2° with the installed gear a third of a pitch out of phase."""
    return Simulator(paper.sim_config(), Layout(
        x_m=0.51, y_m=-0.01, psi_rad=math.radians(2.0),
        tooth_phase_rad=paper.scene.gear.pitch_angle_rad / 3))


@pytest.mark.slow
def test_no_descent_interpenetrates_beyond_half_a_millimetre(tilted: Simulator) -> None:
    cases = _sweep_cases()
    assert len(cases) >= 40
    worst = []
    for dx, dy, dpsi in cases:
        rec, start = _descent(tilted, dx, dy, dpsi)
        assert rec.status == "success", (dx, dy, dpsi, rec.reason)  # no reflex, no instability
        deepest, pair = _deepest_penetration(tilted, start, rec)
        worst.append((deepest, pair, (dx, dy, dpsi)))
    deepest, pair, case = max(worst)
    assert deepest <= PENETRATION_MAX_M, (deepest, pair, case)


@pytest.mark.slow
@pytest.mark.parametrize("off_m", [0.015, 0.025, 0.035])
@pytest.mark.parametrize("direction", [(1.0, 0.0), (0.0, -1.0), (-0.6, 0.8)])
def test_a_gear_off_the_axis_stops_on_the_shaft_top(paper, off_m: float,
                                                    direction: tuple[float, float]) -> None:
    sim = Simulator(paper.sim_config(), paper.layout.nominal())
    rec, _ = _descent(sim, off_m * direction[0], off_m * direction[1])
    bottom = rec.x_pos[-1, 2]
    assert abs(bottom - sim.geometry.shaft_top_z_m) <= REST_TOL_M, bottom
    assert rec.truth.final["touches_shaft_top"]
    # what the robot sees: its setpoint went on down, its estimated force rose
    assert rec.f_hat[-1, 2] < -0.8 * K_Z_DESCENT * DESCENT_BELOW_TOP_M
    assert abs(rec.f_hat[0, 2]) < 2.0


@pytest.mark.slow
@pytest.mark.parametrize("tooth_model", ["pin", "prism"])
def test_a_shaft_face_under_the_rim_stops_the_gear_on_the_top(paper, tooth_model: str) -> None:
    """The shaft's face 27.7-29.2 mm from the gear's axis, under the rim between the web
    (27.5 mm) and the pins' inner edge (29.3 mm), where the pin rim is empty: the pins
    over the shaft's top (every pin within 14.6° of the face's normal) stop the gear
    there, whatever the pins' phase."""
    sc = paper.with_tooth_model(tooth_model)
    sim = Simulator(sc.sim_config(), sc.layout.nominal())
    half = sc.scene.shaft.side_m / 2
    for face_m in (0.0277, 0.0285, 0.0292):
        for sign in (1.0, -1.0):
            for dpsi in (0.0, 2.0, 4.0, 6.0):  # half a pitch (12°) of pin phases
                rec, _ = _descent(sim, sign * (face_m + half), 0.0, dpsi)
                bottom = rec.x_pos[-1, 2] - sim.geometry.shaft_top_z_m
                assert abs(bottom) <= REST_TOL_M, (face_m, sign, dpsi, bottom)
                assert rec.truth.final["touches_shaft_top"], (face_m, sign, dpsi)


@pytest.mark.slow
@pytest.mark.parametrize("direction", [(0.0, -1.0), (1.0, 0.0), (-0.7, -0.7)])
def test_a_gear_beyond_the_shaft_stops_on_the_housing(paper, direction) -> None:
    sim = Simulator(paper.sim_config(), paper.layout.nominal())  # ψ = 0: G's axes are the world's
    rec, _ = _descent(sim, 0.055 * direction[0], 0.055 * direction[1])
    assert abs(rec.x_pos[-1, 2] - sim.cfg.scene.housing.height_m) <= REST_TOL_M
    assert rec.truth.final["touches_housing"] and not rec.truth.final["touches_shaft_top"]
    assert rec.status == "success"
    insert = SubtaskPlan(subtask="insert", goal="engage", engagement_m=0.01,
                         stiffness=rec_stiffness(sim), setpoint=_hold_here(sim))
    assert "rests on the housing" in sim.run_subtask(insert).reason


def rec_stiffness(sim: Simulator) -> np.ndarray:
    k = sim.cfg.control.stiffness()
    k[2] = K_Z_DESCENT
    return k


def _hold_here(sim: Simulator):
    from assemblylearn.seam.trajectory import hold
    p, q = sim.tcp_pose()
    return hold(pos=p - np.array([0.0, 0.0, 0.01]), quat=q, duration_s=0.2, dt_s=sim.dt_s)


@pytest.mark.slow
def test_a_gear_beyond_the_shaft_towards_the_installed_gear_stops_on_it(paper) -> None:
    sim = Simulator(paper.sim_config(), paper.layout.nominal())
    rec, _ = _descent(sim, 0.0, 0.055)
    z = rec.x_pos[rec.t > 1.0, 2] - sim.geometry.teeth_top_z_m
    assert z.min() >= -REST_TOL_M  # it never sinks into the installed gear …
    assert np.median(z) <= REST_TOL_M  # … and lies on it


def test_the_installed_gears_hinge_comes_to_rest(paper) -> None:
    """Its dry friction stops a spinning installed gear, with no limit cycle after it."""
    sim = Simulator(paper.sim_config(), paper.layout.nominal())
    m, d = sim.model, sim.data
    dof = m.jnt_dofadr[m.joint("installed_hinge").id]
    for w0 in (0.1, 1.0, 3.0):
        sim.reset()
        d.qvel[dof] = w0
        w = []
        for _ in range(300):
            d.ctrl[:] = d.qfrc_bias[:7]
            mujoco.mj_step(m, d)
            w.append(d.qvel[dof])
        assert np.max(np.abs(w[150:])) < 1e-3, (w0, np.max(np.abs(w[150:])))


@pytest.mark.slow
def test_a_gear_set_down_on_the_installed_gear_comes_to_rest(paper) -> None:
    sim = Simulator(paper.sim_config(), paper.layout.nominal())
    p0, q0 = sim.shaft_top_pose(height_m=START_ABOVE_TOP_M, dy_m=0.055)
    p1, _ = sim.shaft_top_pose(height_m=-DESCENT_BELOW_TOP_M, dy_m=0.055)
    sim.place_tcp(p0, q0)
    k = sim.cfg.control.stiffness()
    k[2] = K_Z_DESCENT
    rec = sim.run_subtask(SubtaskPlan(
        subtask="insert", goal="reach", stiffness=k,
        setpoint=min_jerk(pos0=p0, quat0=q0, pos1=p1, quat1=q0, duration_s=1.0,
                          dt_s=sim.dt_s, hold_s=2.0)))
    z = rec.x_pos[rec.t > 2.5, 2] - sim.geometry.teeth_top_z_m
    assert np.ptp(z) <= 0.2e-3 and abs(np.median(z)) <= REST_TOL_M
    assert rec.truth.final["touches_installed_gear"]


@pytest.mark.slow
def test_a_centred_descent_seats(paper) -> None:
    sim = Simulator(paper.sim_config(), Layout(x_m=0.5, y_m=0.0, tooth_phase_rad=0.0))
    rec, _ = _descent(sim, 0.0, 0.0)
    assert rec.truth.final["seated"], rec.summary
    assert rec.truth.final["touches_shoulder"]


def _insertion(sim: Simulator, paper, dx_m: float, dy_m: float) -> TrialRecord:
    """The scripted insertion at the default stiffness, from the approach pose over the offset."""
    plans = scripted_plans(sim, paper.trial, taught_dx_m=dx_m, taught_dy_m=dy_m)
    p, q = sim.shaft_top_pose(height_m=paper.trial.approach_height_m, dx_m=dx_m, dy_m=dy_m)
    sim.place_tcp(p, q)
    return sim.run_subtask(plans[1])


# The geometry's capture region is 3.3 mm along a side (clearance 0.3 mm + chamfers 2 and
# 1 mm). The arm's unknown joint friction moves the touchdown by up to 0.3 mm, so with it the
# gear must be guided in from the geometry's region less that shift less a 0.5 mm margin for
# contact details that change between MuJoCo releases (2.8 mm on a diagonal held under 4.0
# and not under 4.1): 2.5 mm commanded, in all eight directions. Beyond it by the same margin
# (3.8 mm along a side) the gear rests on the top. Without the friction, the geometry's region
# itself (below).
CAPTURE_MARGIN_MM = 0.5
CAPTURED_MM = (0.0, 1.0, 2.0, 3.3 - 0.3 - CAPTURE_MARGIN_MM)
DIRECTIONS = [(math.cos(a), math.sin(a)) for a in np.arange(8) * math.pi / 4]


@pytest.mark.slow
@pytest.mark.parametrize("layout_seed", [None, 7])
def test_the_chamfers_guide_the_gear_in_from_within_their_region(paper, layout_seed: int | None) -> None:
    """Clearance 0.3 mm + chamfers 2 mm (shaft) and 1 mm (hole): the geometry captures 3.3 mm."""
    lay = paper.layout.nominal() if layout_seed is None else paper.sample_layout(layout_seed)
    sim = Simulator(paper.sim_config(), lay)
    missed = []
    for r_mm in CAPTURED_MM:
        for ux, uy in DIRECTIONS[: 1 if r_mm == 0 else None]:
            rec = _insertion(sim, paper, r_mm * ux / 1000, r_mm * uy / 1000)
            if rec.status != "success":
                missed.append((r_mm, round(ux, 2), round(uy, 2), rec.reason))
    assert not missed, missed
    for ux, uy in DIRECTIONS[::2]:  # along the sides, beyond the capture region
        r_m = (3.3 + CAPTURE_MARGIN_MM) / 1000
        rec = _insertion(sim, paper, r_m * ux, r_m * uy)
        assert rec.status == "failed" and "rests on the shaft top" in rec.reason, rec.reason


@pytest.mark.slow
@pytest.mark.parametrize("layout_seed", [11, 12])
def test_without_the_arms_unknown_friction_the_capture_is_the_geometrys(paper,
                                                                        layout_seed: int) -> None:
    """The capture region is the geometry's once the arm's unknown joint friction is taken
    away (the rest of the mismatch, the payload error, stays): the gear touches down where it
    is sent, every touchdown from 0 to 3.2 mm in all eight directions is guided onto the
    shaft, and from 3.5 mm along a side (beyond the 3.3 mm the chamfers reach) it rests on
    the top, while 3.5 mm along a diagonal (2.5 mm per side) is still captured. With the
    friction, what is left (the test above) is the friction's: it moves the touchdown
    by up to 0.3 mm and holds a gear whose chamfer faces share the press on a diagonal."""
    sc = dataclasses.replace(paper, mismatch=dataclasses.replace(paper.mismatch,
                                                                 joint_frictionloss_nm=0.0))
    sim = Simulator(sc.sim_config(), sc.sample_layout(layout_seed))
    geo = sim.geometry
    missed = []
    for r_mm in (0.0, 1.0, 2.0, 3.0, 3.2):
        for ux, uy in DIRECTIONS[: 1 if r_mm == 0 else None]:
            rec = _insertion(sim, sc, r_mm * ux / 1000, r_mm * uy / 1000)
            down = rec.x_pos[:, 2] <= geo.shaft_top_z_m  # its bottom face at the top's height
            assert down.any() and not down[0]
            touch = rec.x_pos[int(np.argmax(down)), :2]
            assert abs(np.linalg.norm(touch - geo.shaft_xy_m) - r_mm / 1000) < 0.05e-3
            if rec.status != "success":
                missed.append((r_mm, round(ux, 2), round(uy, 2), rec.reason))
    assert not missed, missed
    for k, (ux, uy) in enumerate(DIRECTIONS):
        rec = _insertion(sim, sc, 0.0035 * ux, 0.0035 * uy)
        if k % 2 == 0:
            assert rec.status == "failed" and "rests on the shaft top" in rec.reason, rec.reason
        else:
            assert rec.status == "success", rec.reason


# ---------------------------------------------------------------- the geometry itself
def _inside_gear(sim: Simulator, pts_gear: np.ndarray) -> np.ndarray:
    """Which points (gear frame, shape (n, 3) [m]) lie inside any of the gear's solids."""
    m, d = sim.model, sim.data
    mujoco.mj_forward(m, d)
    gear = m.body("gear").id
    r_g, p_g = d.xmat[gear].reshape(3, 3), d.xpos[gear]
    world = pts_gear @ r_g.T + p_g
    inside = np.zeros(len(world), dtype=bool)
    for i in range(m.ngeom):
        b = m.geom_bodyid[i]
        if b != gear and m.body_parentid[b] != gear:
            continue
        r, p = d.geom_xmat[i].reshape(3, 3), d.geom_xpos[i]
        local = (world - p) @ r
        if m.geom_type[i] == mujoco.mjtGeom.mjGEOM_BOX:
            inside |= np.all(np.abs(local) <= m.geom_size[i] + 1e-9, axis=1)
        else:
            mesh = m.geom_dataid[i]
            v = m.mesh_vert[m.mesh_vertadr[mesh]: m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
            eq = ConvexHull(v).equations
            inside |= np.all(local @ eq[:, :3].T + eq[:, 3] <= 1e-9, axis=1)
    return inside


def test_the_gear_is_solid_from_its_hole_to_its_rim(paper) -> None:
    sim = Simulator(paper.sim_config(), paper.layout.nominal())
    sc = sim.cfg.scene
    g, w, c = sc.gear, sc.hole_half_m, sc.gear.hole_chamfer_m
    rng = np.random.default_rng(0)
    n = 40_000
    pts = np.column_stack([rng.uniform(-g.root_radius_m, g.root_radius_m, (n, 2)),
                           rng.uniform(g.hub_projection_m + 1e-5, g.thickness_m - 1e-5, n)])
    r = np.hypot(pts[:, 0], pts[:, 1])
    half = np.max(np.abs(pts[:, :2]), axis=1)
    inside = _inside_gear(sim, pts)
    # the hole, and its entry chamfer (a hole wider by c - z below z = c), is empty …
    hole = half < w + np.maximum(c - pts[:, 2], 0.0) - 1e-6
    assert not np.any(inside & hole)
    # … and everything else out to the rim's solid part is material
    solid = ~hole & (half > w + np.maximum(c - pts[:, 2], 0.0) + 1e-6) & (r < g.rim_inner_radius_m)
    assert np.all(inside[solid]), pts[solid & ~inside][:5]


def test_the_shaft_tip_is_the_exact_frustum(paper) -> None:
    sim = Simulator(paper.sim_config(), paper.layout.nominal())
    m, d = sim.model, sim.data
    mujoco.mj_forward(m, d)
    g = m.geom("shaft_tip").id
    mesh = m.geom_dataid[g]
    v = m.mesh_vert[m.mesh_vertadr[mesh]: m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
    world = v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
    shaft = m.body("shaft").id
    local = (world - d.xpos[shaft]) @ d.xmat[shaft].reshape(3, 3)  # in the shaft's frame
    s = sim.cfg.scene.shaft
    top = sim.cfg.scene.shaft_top_z_m
    half, c = s.side_m / 2, s.tip_chamfer_m
    expected = {(sx * h, sy * h, z) for h, z in ((half, top - c), (half - c, top))
                for sx in (1, -1) for sy in (1, -1)}
    assert len(local) == 8
    for p in local:
        assert min(np.linalg.norm(p - np.array(e)) for e in expected) < 1e-6, p


def test_every_gear_solid_collides_with_every_gearbox_solid(paper) -> None:
    """Nothing is filtered but the entry chamfers' redundant pairs (they meet the tip only)."""
    sim = Simulator(paper.sim_config(), paper.layout.nominal())
    m = sim.model
    gear_ids = [i for i in range(m.ngeom) if m.geom_contype[i]]
    box_ids = [i for i in range(m.ngeom) if m.geom_conaffinity[i]]
    names = {m.geom(i).name.rstrip("0123456789") for i in gear_ids}
    assert {"hole_wall+x", "hole_base+x", "hole_chamfer+x", "gear_web", "gear_tooth"} <= names
    assert {m.geom(i).name.rstrip("0123456789") for i in box_ids} == {
        "shaft_tip", "shaft_body", "shoulder", "housing", "fixed_tooth", "fixed_web"}
    for a in gear_ids:
        for b in box_ids:
            collides = bool(m.geom_contype[a] & m.geom_conaffinity[b])
            chamfer = m.geom_contype[a] == ENTRY_BIT
            expected = not chamfer or m.geom(b).name == "shaft_tip"
            assert collides == expected, (m.geom(a).name, m.geom(b).name)
    assert GEAR_BIT != ENTRY_BIT
