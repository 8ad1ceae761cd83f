"""Monitors: phase error convention, final-state assessment and failure reasons."""

from __future__ import annotations

import math

import numpy as np
import pytest

from assemblylearn.scenario.layout import Layout
from assemblylearn.seam import rotations
from assemblylearn.sim import monitors
from assemblylearn.sim.simulator import Simulator


def _geo(paper, lay: Layout) -> monitors.GearboxGeometry:
    return Simulator(paper.sim_config(), lay).geometry


def test_phase_error_of_an_aligned_gear_is_the_layouts_phase(paper) -> None:
    for phase in (-0.09, 0.0, 0.05):
        lay = Layout(x_m=0.5, y_m=0.01, psi_rad=0.03, tooth_phase_rad=phase)
        geo = _geo(paper, lay)
        aligned = rotations.quat_multiply(rotations.euler_to_quat_wxyz(0, 0, lay.psi_rad),
                                          rotations.euler_to_quat_wxyz(math.pi, 0, 0))
        e = monitors.phase_error(geo, aligned[None], np.zeros(1))[0]
        assert math.isclose(e, phase, abs_tol=1e-12)
        # one pitch of turn changes nothing; counter-rotating meshed gears keep the phase
        p = geo.pitch_rad
        turned = rotations.quat_multiply(rotations.euler_to_quat_wxyz(0, 0, p), aligned)
        assert math.isclose(monitors.phase_error(geo, turned[None], np.zeros(1))[0], phase,
                            abs_tol=1e-9)
        rolled = rotations.quat_multiply(rotations.euler_to_quat_wxyz(0, 0, 0.2), aligned)
        assert math.isclose(monitors.phase_error(geo, rolled[None], np.array([-0.2]))[0],
                            phase, abs_tol=1e-9)


def test_assessment_and_reasons(paper) -> None:
    lay = Layout(x_m=0.5, y_m=0.0)
    geo = _geo(paper, lay)
    mon = paper.monitors
    seated = np.array([0.5002, 0.0, geo.seat_z_m + 0.0002])
    s = monitors.assess_final(geo, mon, tcp_pos=seated, phase_rad=0.002)
    assert s["seated"] and s["meshed"] and s["on_axis"]
    # pressed flank to flank by the wiggle (1.3°): still in mesh
    s = monitors.assess_final(geo, mon, tcp_pos=seated, phase_rad=math.radians(1.3))
    assert s["seated"] and s["meshed"]
    s = monitors.assess_final(geo, mon, tcp_pos=seated, phase_rad=0.08)  # 4.6°
    assert s["seated"] and not s["meshed"]
    on_top = np.array([0.505, 0.0, geo.shaft_top_z_m])
    s = monitors.assess_final(geo, mon, tcp_pos=on_top, phase_rad=0.0)
    assert not s["seated"] and "rests on the shaft top, 5.0 mm" in monitors.why_not_assembled(
        geo, s)
    beside = np.array([0.46, 0.0, geo.seat_z_m + 0.005])
    s = monitors.assess_final(geo, mon, tcp_pos=beside, phase_rad=0.0)
    assert not s["seated"] and monitors.why_not_assembled(geo, s).startswith("off the shaft")
    on_teeth = np.array([0.5, 0.0, geo.teeth_top_z_m])
    s = monitors.assess_final(geo, mon, tcp_pos=on_teeth, phase_rad=0.09)
    assert "installed gear's teeth" in monitors.why_not_assembled(geo, s)


def test_set_tooth_phase_turns_the_installed_gear_to_that_phase(paper) -> None:
    lay = Layout(x_m=0.5, y_m=0.0, psi_rad=0.01, tooth_phase_rad=0.03)
    sim = Simulator(paper.sim_config(), lay)
    aligned = rotations.quat_multiply(rotations.euler_to_quat_wxyz(0, 0, lay.psi_rad),
                                      rotations.euler_to_quat_wxyz(math.pi, 0, 0))
    for target in (-0.08, 0.0, 0.1):
        sim.set_tooth_phase(target)
        hinge = sim.data.qpos[sim.model.joint("installed_hinge").qposadr[0]]
        e = monitors.phase_error(sim.geometry, aligned[None], np.array([hinge]))[0]
        assert math.isclose(e, target, abs_tol=1e-12)


def test_reasons_follow_what_the_gear_touches(paper) -> None:
    geo = _geo(paper, Layout(x_m=0.5, y_m=0.0))
    mon = paper.monitors

    def reason(pos: list[float], touching: set[str]) -> str:
        s = monitors.assess_final(geo, mon, tcp_pos=np.array(pos), phase_rad=0.0,
                                  touching=touching)
        return monitors.why_not_assembled(geo, s)

    top = geo.shaft_top_z_m
    assert reason([0.53, 0.0, top], {"shaft_top"}).startswith(
        "blocked: gear rests on the shaft top, 30.0 mm off its axis")
    assert reason([0.5, 0.055, geo.teeth_top_z_m], {"installed_gear"}).startswith(
        "blocked: gear rests on the installed gear, 55.0 mm from the shaft axis")
    assert reason([0.5, -0.055, 0.1], {"housing"}).startswith("blocked: gear rests on the housing")
    assert reason([0.45, 0.0, top - 0.01], {"shaft_side"}).startswith(
        "off the shaft: gear against the shaft's side")
    # touching nothing: held above the shaft, or beside it
    assert reason([0.51, 0.0, top + 0.004], set()).startswith("not down: gear held 4.0 mm above")
    assert reason([0.56, 0.0, top - 0.01], set()).startswith("off the shaft: gear beside the shaft")
    with pytest.raises(ValueError, match="unknown supports"):
        monitors.assess_final(geo, mon, tcp_pos=np.array([0.5, 0, top]), phase_rad=0.0,
                              touching={"table"})
