"""Shared fixtures: scenario, layouts, simulators (real MuJoCo physics, short horizons)."""

from __future__ import annotations

import math

import pytest

from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.loader import Scenario, load_scenario


@pytest.fixture(scope="session")
def paper() -> Scenario:
    return load_scenario("paper")


def corner_layouts(sc: Scenario) -> list[Layout]:
    """Five layouts spanning the paper's ±30 mm / ±3° box: its centre and four corners."""
    ls = sc.layout
    s, p = ls.spread_xy_m, math.radians(ls.spread_psi_deg)
    pitch = sc.scene.gear.pitch_angle_rad
    pts = [(0.0, 0.0, 0.0), (s, s, p), (-s, s, -p), (s, -s, -p), (-s, -s, p)]
    phases = [0.0, 0.4, -0.45, 0.2, -0.1]  # fractions of a pitch, both signs
    return [Layout(x_m=ls.nominal_x_m + dx, y_m=ls.nominal_y_m + dy, psi_rad=dpsi,
                   tooth_phase_rad=f * pitch) for (dx, dy, dpsi), f in zip(pts, phases, strict=False)]


@pytest.fixture(scope="session", autouse=True)
def _part_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Decompositions made by the tests go to a folder of the test run's own."""
    import os

    os.environ["ASSEMBLYLEARN_CACHE"] = str(tmp_path_factory.mktemp("cache"))
