"""Config defaults (the paper's), TOML loading and its errors; the three search spaces."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from assemblylearn.errors import ConfigError, OptimizationError
from assemblylearn.optimization import (
    OptimizationConfig,
    Parameter,
    SearchSpace,
    Stage2Config,
    insertion_stage1_space,
    insertion_stage2_space,
    load_optimization_config,
    make_engine,
    pushing_space,
    stiffness_from_params,
)
from assemblylearn.optimization.config import PushConfig, Stage1Config

MM, DEG = 1e-3, math.pi / 180.0


def test_defaults_are_the_papers() -> None:
    cfg = OptimizationConfig()
    assert cfg.optimizer == "bo"
    assert cfg.budgets == (60, 50, 30)
    assert cfg.stage1.x_offset_m == (-0.0075, 0.0075) and cfg.stage1.psi_offset_deg == (-5.0, 5.0)
    assert cfg.stage2.x_offset_m == (-0.001, 0.001) and cfg.stage2.psi_offset_deg == (-1.0, 1.0)
    assert cfg.stage2.z_offset_m == (-0.015, 0.0)
    assert cfg.stage2.k_translational_n_per_m == (1000.0, 4000.0)
    assert cfg.stage2.k_rotational_nm_per_rad == (500.0, 5000.0)
    assert cfg.push.z_offset_m == (-0.020, 0.0) and cfg.push.alpha_deg == (0.0, 15.0)
    assert cfg.push.k_z_n_per_m == (1000.0, 4000.0) and cfg.push.omega_rad_per_s == 1.0
    assert cfg.insertion_cost.subtask_time_s == 4.0 and cfg.push_cost.subtask_time_s == 8.0
    assert cfg.push_cost.force_n == 15.0


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "opt.toml"
    p.write_text(text)
    return p


def test_toml_round_trip(tmp_path: Path) -> None:
    p = write(tmp_path, """
[optimization]
optimizer = "tpe"
seed = 7
[optimization.stage1]
x_offset_m = [-0.005, 0.005]
budget = 12
[optimization.insertion_cost]
gain_penalty = 30.0
""")
    cfg = load_optimization_config(p)
    assert cfg.optimizer == "tpe" and cfg.seed == 7
    assert cfg.stage1.x_offset_m == (-0.005, 0.005) and cfg.budgets == (12, 50, 30)
    assert cfg.insertion_cost.gain_penalty == 30.0


@pytest.mark.parametrize(("text", "words"), [
    ("[optimization.stage1]\nx_offset_m = [0.01, -0.01]\n",
     ["stage1", "x_offset_m", "min 0.01", "max -0.01"]),
    ("[optimization.stage2]\nk_rotational_nm_per_rad = [5000, 500]\n", ["stage2", "k_rotational_nm_per_rad"]),
    ("[optimization.push]\nalpha_deg = [15, 0]\n", ["push", "alpha_deg"]),
    ("[optimization.stage1]\nbudget = 0\n", ["stage1", "budget", "0"]),
    ("[optimization.push]\nbudget = -3\n", ["push", "budget", "-3"]),
    ("[optimization]\noptimizer = \"sgd\"\n", ["optimizer", "sgd"]),
    ("[optimization.stage1]\nx_ofset_m = [0, 1]\n", ["x_ofset_m", "unknown"]),
])
def test_bad_config_is_a_clear_error(tmp_path: Path, text: str, words: list[str]) -> None:
    p = write(tmp_path, "[optimization]\n" + text if not text.startswith("[optimization]\n") else text)
    with pytest.raises(ConfigError) as err:
        load_optimization_config(p)
    msg = str(err.value)
    assert str(p) in msg
    for w in words:
        assert w in msg


def test_unknown_optimizer_in_code_is_a_clear_error() -> None:
    space = insertion_stage1_space(x_m=0.0, y_m=0.0, psi_rad=0.0)
    with pytest.raises(OptimizationError, match="unknown optimizer 'sgd'"):
        make_engine("sgd", space)
    with pytest.raises(ValueError, match="unknown optimizer"):
        OptimizationConfig(optimizer="sgd")  # type: ignore[arg-type]


def test_stage_digest_ignores_budget_and_seed_but_not_ranges() -> None:
    base = OptimizationConfig()
    other_budget = OptimizationConfig(seed=3, stage1=base.stage1.__class__(budget=5))
    other_range = OptimizationConfig(stage1=base.stage1.__class__(x_offset_m=(-0.001, 0.001)))
    assert base.stage_digest("stage1") == other_budget.stage_digest("stage1")
    assert base.stage_digest("stage1") != other_range.stage_digest("stage1")
    assert base.stage_digest("stage2") == other_range.stage_digest("stage2")
    assert base.stage_digest("stage1") != OptimizationConfig(optimizer="random").stage_digest("stage1")


# ----------------------------------------------------------------------------- spaces
def test_stage1_space_is_centred_on_the_learned_pose() -> None:
    s = insertion_stage1_space(x_m=0.5, y_m=-0.1, psi_rad=0.2)
    assert s.names == ("x_m", "y_m", "psi_rad")
    np.testing.assert_allclose(s.lower, [0.5 - 7.5 * MM, -0.1 - 7.5 * MM, 0.2 - 5 * DEG], atol=1e-15)
    np.testing.assert_allclose(s.upper, [0.5 + 7.5 * MM, -0.1 + 7.5 * MM, 0.2 + 5 * DEG], atol=1e-15)
    assert [p.unit for p in s.parameters] == ["m", "m", "rad"]


def test_stage2_space_per_axis_and_shared() -> None:
    s = insertion_stage2_space(x_m=0.5, y_m=0.0, psi_rad=0.0, z_f_m=0.2)
    assert s.dim == 10
    assert s["z_m"].low == pytest.approx(0.2 - 15 * MM, abs=1e-15) and s["z_m"].high == 0.2
    assert s["x_m"].low == pytest.approx(0.5 - MM, abs=1e-15)
    assert s["psi_rad"].high == pytest.approx(DEG, abs=1e-15)
    assert (s["k_y_n_per_m"].low, s["k_y_n_per_m"].high) == (1000.0, 4000.0)
    assert (s["k_theta_nm_per_rad"].low, s["k_theta_nm_per_rad"].high) == (500.0, 5000.0)
    shared = insertion_stage2_space(x_m=0.5, y_m=0.0, psi_rad=0.0, z_f_m=0.2,
                                    cfg=Stage2Config(stiffness="shared"))
    assert shared.names == ("x_m", "y_m", "z_m", "psi_rad", "k_translational_n_per_m",
                            "k_rotational_nm_per_rad")


def test_pushing_space() -> None:
    s = pushing_space(z_opt_m=0.18)
    assert s.names == ("z_m", "k_z_n_per_m", "alpha_rad")
    assert (s["z_m"].low, s["z_m"].high) == (pytest.approx(0.16, abs=1e-15), 0.18)
    assert s["alpha_rad"].low == 0.0 and s["alpha_rad"].high == pytest.approx(15 * DEG, abs=1e-15)


def test_unit_cube_round_trip_and_clipping() -> None:
    s = insertion_stage2_space(x_m=0.5, y_m=0.0, psi_rad=0.0, z_f_m=0.2)
    u = np.linspace(0.0, 1.0, s.dim)
    p = s.from_unit(u)
    assert s.contains(p)
    np.testing.assert_allclose(s.to_unit(p), u, atol=1e-12)
    clipped = s.from_unit(np.full(s.dim, 1.5))
    assert clipped == {q.name: q.high for q in s.parameters}
    with pytest.raises(OptimizationError, match="missing"):
        s.to_unit({"x_m": 0.5})
    assert SearchSpace.from_json(s.to_json()) == s


def test_bad_parameter_ranges_are_errors() -> None:
    with pytest.raises(OptimizationError, match=r"min 2\.0 must be below max 1\.0"):
        Parameter(name="k", low=2.0, high=1.0, unit="N/m")
    with pytest.raises(OptimizationError, match="finite"):
        insertion_stage1_space(x_m=float("nan"), y_m=0.0, psi_rad=0.0)
    with pytest.raises(OptimizationError, match="repeat"):
        a = Parameter(name="a", low=0, high=1, unit="")
        SearchSpace((a, a))


def test_stiffness_from_params() -> None:
    base = np.array([2500.0, 2500, 2500, 500, 500, 500])
    np.testing.assert_array_equal(stiffness_from_params({"k_z_n_per_m": 1200.0}, base),
                                  [2500, 2500, 1200, 500, 500, 500])
    np.testing.assert_array_equal(
        stiffness_from_params({"k_translational_n_per_m": 3000.0, "k_rotational_nm_per_rad": 900.0,
                               "x_m": 0.1}, base), [3000, 3000, 3000, 900, 900, 900])


def test_the_push_confirmation_takes_at_most_a_third_of_its_budget() -> None:
    assert PushConfig(budget=30).confirm_plan() == (24, 3, 2)
    assert PushConfig(budget=25).confirm_plan() == (19, 3, 2)
    assert PushConfig(budget=10).confirm_plan() == (7, 3, 1)  # fewer runs first
    assert PushConfig(budget=6).confirm_plan() == (4, 2, 1)  # then fewer candidates
    assert PushConfig(budget=2).confirm_plan() == (2, 0, 1)
    assert PushConfig(budget=30, confirm_candidates=0).confirm_plan() == (30, 0, 2)
    # with the nominal push run beside the candidates, as often as each
    assert PushConfig(budget=30).confirm_plan(reference=True) == (22, 3, 2)
    assert PushConfig(budget=8).confirm_plan(reference=True) == (5, 2, 1)
    assert PushConfig(budget=4).confirm_plan(reference=True) == (2, 1, 1)
    assert PushConfig(budget=3).confirm_plan(reference=True) == (3, 0, 1)
    with pytest.raises(ValueError, match="confirm_runs: must be a whole number"):
        PushConfig(confirm_runs=-1)


def test_stage_digests_of_a_config_without_a_search_are_those_of_earlier_runs() -> None:
    """Stores written before the search by touch existed keep their identity: the digests
    of the default config as it was then (e_z failing at its first sample over ē_z, a push
    home within 1 mm), pinned from the release before it; the e_z test held to the end and
    the 0.6 mm home make other stores."""
    now = OptimizationConfig()
    c = dataclasses.replace(
        now, insertion_cost=dataclasses.replace(now.insertion_cost, ez_test="first"),
        push_cost=dataclasses.replace(now.push_cost, ez_test="first", home_tolerance_m=0.001))
    assert c.stage_digest("stage1").startswith("82c1613390be4bcf")
    assert c.stage_digest("stage2").startswith("26db1d14e18fb1e6")
    assert c.stage_digest("push").startswith("1a3762808c220437")
    assert all(now.stage_digest(s) != c.stage_digest(s) for s in ("stage1", "stage2", "push"))
    verified = dataclasses.replace(c, insertion_cost=dataclasses.replace(
        c.insertion_cost, variant="verified"))
    assert verified.stage_digest("stage1") != c.stage_digest("stage1")


def test_search_ranges_must_be_positive_but_the_sweep() -> None:
    from assemblylearn.errors import ConfigError

    with pytest.raises((ValueError, ConfigError), match="search_pitch_m"):
        Stage1Config(search_pitch_m=(0.0, 0.004))
    assert Stage1Config(search_psi_sweep_deg=(0.0, 4.0)).search_ranges() == \
        {"psi_sweep_deg": (0.0, 4.0)}


def test_the_search_parameters_have_one_list() -> None:
    """Stage 1's ranges, the search space's names and units and a stored skill's search
    parameters all follow ``SearchParameters``' fields."""
    import dataclasses as dc

    from assemblylearn.optimization.config import Stage1Config
    from assemblylearn.optimization.space import insertion_stage1_space, search_parameter_name
    from assemblylearn.scenario.search import (
        SearchParameters,
        config_name,
        search_parameter_names,
    )

    names = search_parameter_names()
    assert set(SearchParameters().to_dict()) == set(names)
    ranged = {f.name for f in dc.fields(Stage1Config) if f.name.startswith("search_")}
    assert ranged == {f"search_{config_name(n)}" for n in names}
    cfg = Stage1Config(**{f: (0.001, 0.002) for f in ranged})
    space = insertion_stage1_space(x_m=0.5, y_m=0.0, psi_rad=0.0, cfg=cfg, search=True)
    units = {p.name: p.unit for p in space.parameters}
    assert {search_parameter_name(config_name(n)) for n in names} <= set(units)
    assert units["search_speed_m_s"] == "m/s" and units["search_psi_sweep_rad"] == "rad"
