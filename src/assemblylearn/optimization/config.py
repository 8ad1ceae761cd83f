"""``OptimizationConfig``: search ranges, budgets, cost gains and engine options.

The defaults are the paper's (§V-C, §V-D) and docs/design.md's "Task optimization" table. Every
range is a ``(min, max)`` pair relative to the centre that the stage is built around (the
learned final pose, stage 1's best, ...), except the stiffness and α ranges, which are
absolute. A TOML file holds them under an ``[optimization]`` table::

    [optimization]
    optimizer = "bo"
    seed = 0

    [optimization.stage1]
    x_offset_m = [-0.0075, 0.0075]
    budget = 60

    [optimization.insertion_cost]
    gain_penalty = 20.0

Cost terms are divided by reference scales so that the gains are unitless; the reasons
behind each default scale are given in the cost configs' docstrings.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from assemblylearn.config import load_toml, require, require_positive, to_mapping
from assemblylearn.optimization.cost_config import InsertionCostConfig, PushCostConfig
from assemblylearn.optimization.engine_config import BoConfig, CmaConfig, TpeConfig
from assemblylearn.scenario.search import config_name, search_parameter_names

Optimizer = Literal["bo", "random", "cma", "tpe"]
OPTIMIZERS: tuple[Optimizer, ...] = ("bo", "random", "cma", "tpe")
Stage = Literal["stage1", "stage2", "push"]
STAGES: tuple[Stage, ...] = ("stage1", "stage2", "push")
StiffnessMode = Literal["per_axis", "shared"]


def _check_range(name: str, rng: tuple[float, float]) -> None:
    """One rule for every ``(min, max)`` pair: finite, and min strictly below max."""
    lo, hi = rng
    require(math.isfinite(lo) and math.isfinite(hi), f"{name}: bounds must be finite, got {list(rng)}")
    require(lo < hi, f"{name}: min {lo!r} must be below max {hi!r}")


def _check_budget(budget: int) -> None:
    require(budget > 0, f"budget: must be a positive number of trials, got {budget!r}")


def confirm_plan(budget: int, candidates: int, runs: int, reference: bool = False
                 ) -> tuple[int, int, int]:
    """(search trials, candidates, runs per candidate) of a stage's ``budget`` whose last
    trials re-run its best ``candidates`` ``runs`` times each: at most a third of the budget
    goes to them; with less budget, fewer runs, then fewer candidates.

    reference: the re-runs also run the robot's own point ``runs`` times; its runs and the
    candidates' fit in a third of the budget rounded up (a cap of 4 still confirms one
    candidate against it), and the search gets the rest."""
    c, r = candidates, runs
    if reference:
        limit = -(-budget // 3)
        while c and (c + 1) * r > limit:
            if r > 1:
                r -= 1
            else:
                c -= 1
        return budget - (c + 1) * r if c else budget, c, r
    while c * r > budget // 3:
        if r > 1:
            r -= 1
        else:
            c -= 1
    return budget - c * r, c, r


def _check_confirm(section: object) -> None:
    for name in ("confirm_candidates", "confirm_runs"):
        value = getattr(section, name)
        require(isinstance(value, int) and not isinstance(value, bool) and value >= 0,
                f"{name}: must be a whole number >= 0, got {value!r}")


@dataclass(frozen=True, kw_only=True)
class InsertionConfirmConfig:
    """An insertion stage's confirmation (0 candidates: none, the default).

    The insertion's trials restart from one saved state and are deterministic, so a
    success seen once may hold only at that one placement of the parts: a search by touch
    whose spiral passes the hole just within its capture, a setpoint on the edge of the
    chamfer's reach. With ``confirm_candidates`` > 0, the stage's last trials run its best
    ``confirm_candidates`` successes and the nominal point (where it succeeded) again,
    ``confirm_runs`` times each, with the setpoint's x, y moved ``confirm_shift_m`` in
    directions spread evenly around the circle (the same for every candidate): to the
    robot, a part placed that far off. The stage returns the point that succeeded most
    often over its own trial and its re-runs (ties: the higher mean J), so a fragile
    success does not displace the robot's own skill. The plan (``confirm_plan`` with the
    nominal point) takes at most a third of the budget rounded up.

    confirm_shift_m: 0.4 mm, twice the per-repetition placement jitter the simulated
    protocol draws (σ = 0.2 mm per axis): a point that holds there holds for most of the
    placements the execution will meet.
    """

    confirm_candidates: int = 0
    confirm_runs: int = 2
    confirm_shift_m: float = 0.0004

    def confirm_plan(self, budget: int) -> tuple[int, int, int]:
        """(search trials, candidates, runs per candidate) of ``budget``."""
        return confirm_plan(budget, self.confirm_candidates, self.confirm_runs,
                            reference=True)


@dataclass(frozen=True, kw_only=True)
class Stage1Config(InsertionConfirmConfig):
    """Insertion, stage 1: where to insert (paper §V-D: x, y ± 7.5 mm, ψ ± 5°).

    x_offset_m, y_offset_m: setpoint offsets from the learned final pose [m].
    psi_offset_deg: offset of the rotation about world z from the learned final pose [deg].
    search_*: for an insertion that searches by touch (``skill.search``), the absolute range
        of each of its tunable parameters (``SearchParameters``: pitch [m], speed [m/s],
        press [N], radius [m], ψ sweep [deg], probe [m]) that stage 1 searches beside x, y,
        ψ; None keeps that parameter at the search's default. Without a search, ignored.
    recentre: with a search, a trial whose search found the hole more than
        ``recentre_min_m`` from where it aimed is followed by the same point moved there
        (``optimization.recentre``); off by default.
    recentre_min_m: 1 mm, under a third of the gearbox's 3.3 mm capture radius: a trial
        aimed that close is captured, and moving it is the engine's business.
    budget: trials.
    """

    x_offset_m: tuple[float, float] = (-0.0075, 0.0075)
    y_offset_m: tuple[float, float] = (-0.0075, 0.0075)
    psi_offset_deg: tuple[float, float] = (-5.0, 5.0)
    search_pitch_m: tuple[float, float] | None = None
    search_speed_m_s: tuple[float, float] | None = None
    search_press_n: tuple[float, float] | None = None
    search_radius_m: tuple[float, float] | None = None
    search_psi_sweep_deg: tuple[float, float] | None = None
    search_probe_m: tuple[float, float] | None = None
    recentre: bool = False
    recentre_min_m: float = 0.001
    budget: int = 60

    def __post_init__(self) -> None:
        _check_range("x_offset_m", self.x_offset_m)
        _check_range("y_offset_m", self.y_offset_m)
        _check_range("psi_offset_deg", self.psi_offset_deg)
        for name, rng in self.search_ranges().items():
            _check_range(f"search_{name}", rng)
            if name == "psi_sweep_deg":
                require(rng[0] >= 0, f"search_{name}: must not be negative, got {list(rng)}")
            else:  # an optimizer's point may lie on a bound
                require(rng[0] > 0, f"search_{name}: must be positive, got {list(rng)}")
        _check_budget(self.budget)
        _check_confirm(self)
        require_positive("confirm_shift_m", self.confirm_shift_m)
        require(isinstance(self.recentre, bool), f"recentre: must be true or false, got "
                                                 f"{self.recentre!r}")
        require_positive("recentre_min_m", self.recentre_min_m)

    def search_ranges(self) -> dict[str, tuple[float, float]]:
        """The searched parameters of the search by touch, by their config names (without
        ``search_``), in their config units."""
        names = [config_name(n) for n in search_parameter_names()]
        return {n: r for n in names if (r := getattr(self, f"search_{n}")) is not None}


@dataclass(frozen=True, kw_only=True)
class Stage2Config(InsertionConfirmConfig):
    """Insertion, stage 2: refine the pose and choose the stiffness (paper §V-D).

    x_offset_m, y_offset_m, psi_offset_deg: around stage 1's best (± 1 mm, ± 1°).
    z_offset_m: the final setpoint height relative to the learned one, [z_f − 15 mm, z_f].
    stiffness: ``per_axis`` searches K_x, K_y, K_z and K_φ, K_θ, K_ψ separately, as the
        paper's stage 2 returns six stiffnesses (4 pose + 6 stiffness = 10 variables);
        ``shared`` searches one translational and one rotational value (6 variables).
    k_translational_n_per_m: range of each translational stiffness [N/m].
    k_rotational_nm_per_rad: range of each rotational stiffness [N·m/rad].
    The damping is not searched: D = 2 ε_D √(M K) (the damping rule) from the chosen K.
    """

    x_offset_m: tuple[float, float] = (-0.001, 0.001)
    y_offset_m: tuple[float, float] = (-0.001, 0.001)
    psi_offset_deg: tuple[float, float] = (-1.0, 1.0)
    z_offset_m: tuple[float, float] = (-0.015, 0.0)
    stiffness: StiffnessMode = "per_axis"
    k_translational_n_per_m: tuple[float, float] = (1000.0, 4000.0)
    k_rotational_nm_per_rad: tuple[float, float] = (500.0, 5000.0)
    budget: int = 50

    def __post_init__(self) -> None:
        _check_range("x_offset_m", self.x_offset_m)
        _check_range("y_offset_m", self.y_offset_m)
        _check_range("psi_offset_deg", self.psi_offset_deg)
        _check_range("z_offset_m", self.z_offset_m)
        require(self.stiffness in ("per_axis", "shared"),
                f"stiffness: must be 'per_axis' or 'shared', got {self.stiffness!r}")
        _check_range("k_translational_n_per_m", self.k_translational_n_per_m)
        _check_range("k_rotational_nm_per_rad", self.k_rotational_nm_per_rad)
        require(self.k_translational_n_per_m[0] > 0 and self.k_rotational_nm_per_rad[0] > 0,
                "stiffness ranges must be positive")
        _check_budget(self.budget)
        _check_confirm(self)
        require_positive("confirm_shift_m", self.confirm_shift_m)


@dataclass(frozen=True, kw_only=True)
class PushConfig:
    """Pushing: press the gear home while wiggling ψ(t) = ψ_opt + α sin(ω t) (paper §V-D).

    z_offset_m: final setpoint height relative to z_opt, [z_opt − 20 mm, z_opt].
    k_z_n_per_m: vertical stiffness range [N/m]; the other axes keep stage 2's values.
    alpha_deg: wiggle amplitude range [deg] (absolute).
    omega_rad_per_s: wiggle angular frequency (not searched).
    confirm_candidates, confirm_runs: the push's last trials run its best candidates again,
        ``confirm_runs`` times each, at tooth phases of their own, and the stage returns the
        one that succeeded most often (``optimize_skill``). At most a third of the budget
        goes to it: with less budget, fewer runs, then fewer candidates. 0 turns it off.
        Where the nominal push lies outside the ranges (so that no push trial ran it), the
        confirmation runs it as often as each candidate is re-run, within a third of the
        budget rounded up (``confirm_plan(reference=True)``), and the stage keeps it unless
        the best candidate succeeded in at least as large a share of its runs (its own
        trial and its re-runs; a tie keeps the candidate).
    blocked_force_fraction: where set, a push never commands more than this fraction of
        the force reflex's threshold (``monitors.safety_force_n``) if the gear is blocked
        anywhere on its way down (on the partner's teeth): its setpoint stays at or above
        the robot's height where the push starts less f / K_z
        (``SubtaskParameters.max_pressing_force_n``). A deeper one
        meets the reflex at some tooth phases and not at others, so a confirmation of a
        few trials passes it. None (the default) bounds nothing.
    """

    z_offset_m: tuple[float, float] = (-0.020, 0.0)
    k_z_n_per_m: tuple[float, float] = (1000.0, 4000.0)
    alpha_deg: tuple[float, float] = (0.0, 15.0)
    omega_rad_per_s: float = 1.0
    budget: int = 30
    confirm_candidates: int = 3
    confirm_runs: int = 2
    blocked_force_fraction: float | None = None

    def __post_init__(self) -> None:
        _check_range("z_offset_m", self.z_offset_m)
        if (f := self.blocked_force_fraction) is not None:
            require(not isinstance(f, bool) and 0 < f <= 1,
                    f"blocked_force_fraction: expected a fraction in (0, 1], got {f!r}")
        _check_range("k_z_n_per_m", self.k_z_n_per_m)
        require(self.k_z_n_per_m[0] > 0, "k_z_n_per_m: stiffness must be positive")
        _check_range("alpha_deg", self.alpha_deg)
        require(self.alpha_deg[0] >= 0, "alpha_deg: the wiggle amplitude cannot be negative")
        require_positive("omega_rad_per_s", self.omega_rad_per_s)
        _check_budget(self.budget)
        _check_confirm(self)

    def confirm_plan(self, reference: bool = False) -> tuple[int, int, int]:
        """(search trials, candidates, runs per candidate) of the budget (``confirm_plan``);
        reference: the confirmation also runs the nominal push."""
        return confirm_plan(self.budget, self.confirm_candidates, self.confirm_runs,
                            reference=reference)


STOP_RULES = ("fixed", "settled")


@dataclass(frozen=True, kw_only=True)
class StopConfig:
    """The stage's stopping rule (``optimization.stopping``); the budgets are its caps.

    rule: ``fixed`` (every stage runs to its cap) or ``settled``.
    min_trials: ``settled`` never stops a stage before this many trials.
    patience: trials the recommendation must survive unchanged.
    ei_tolerance: the expected improvement left below which it may stop, in J's units.
    ei_test: false: no expected-improvement test, the recommendation's survival alone.
    wait_for_design: no stage stops before its engine's design (given and space-filling
        points) and ``patience`` more trials ran; false: a recommendation may also settle
        while the design runs (each of its points a trial that did not displace it).
    prior_runs: where a stage starts from a simulated twin's point (``--prior-from``), it
        runs that point this many times first, and stops there if it succeeded in every
        run on this cell: the twin's own trials stand for the rest of the search, and the
        repeats for the arm's part of it. One success is not enough: a point the twin
        found on an arm of less friction may pass once on the real one and trip its force
        reflex the next time. None (the default): the twin's point runs once, a trial like
        any other.
    """

    rule: str = "fixed"
    min_trials: int = 4
    patience: int = 3
    ei_tolerance: float = 0.05
    ei_test: bool = True
    wait_for_design: bool = True
    prior_runs: int | None = None

    def __post_init__(self) -> None:
        require(self.rule in STOP_RULES,
                f"stop.rule: expected one of {list(STOP_RULES)}, got {self.rule!r}")
        require(isinstance(self.min_trials, int) and self.min_trials >= 1,
                f"stop.min_trials: expected an integer >= 1, got {self.min_trials!r}")
        require(isinstance(self.patience, int) and self.patience >= 1,
                f"stop.patience: expected an integer >= 1, got {self.patience!r}")
        require(math.isfinite(self.ei_tolerance) and self.ei_tolerance > 0,
                f"stop.ei_tolerance: expected a number > 0, got {self.ei_tolerance!r}")
        for name in ("ei_test", "wait_for_design"):
            require(isinstance(getattr(self, name), bool),
                    f"stop.{name}: expected true or false, got {getattr(self, name)!r}")
        k = self.prior_runs
        require(k is None or (isinstance(k, int) and not isinstance(k, bool) and k >= 1),
                f"stop.prior_runs: expected an integer >= 1, got {k!r}")
        require(k is None or self.rule != "fixed",
                "stop.prior_runs: needs rule = \"settled\" (under \"fixed\" every "
                "stage runs to its cap)")


@dataclass(frozen=True, kw_only=True)
class OptimizationConfig:
    """Everything the three optimizations of one subject need, paper defaults throughout.

    optimizer: ``bo`` (BoTorch), or a baseline: ``random``, ``cma``, ``tpe``.
    seed: seeds the engine; a trial store remembers it.
    recommend: which finished trial each stage returns: ``model`` (the highest posterior
        mean of a GP fitted to its trials, for every optimizer) or ``observed`` (the
        highest J); see ``optimization.recommend``.
    """

    optimizer: Optimizer = "bo"
    seed: int = 0
    recommend: str = "model"
    # which trials keep their full 1 kHz record: ``returned`` (each stage's returned trial;
    # every trial's summary and cost terms stay in the journal), ``all`` or ``none``
    keep_records: str = "returned"
    stage1: Stage1Config = field(default_factory=Stage1Config)
    stage2: Stage2Config = field(default_factory=Stage2Config)
    push: PushConfig = field(default_factory=PushConfig)
    insertion_cost: InsertionCostConfig = field(default_factory=InsertionCostConfig)
    push_cost: PushCostConfig = field(default_factory=PushCostConfig)
    bo: BoConfig = field(default_factory=BoConfig)
    cma: CmaConfig = field(default_factory=CmaConfig)
    tpe: TpeConfig = field(default_factory=TpeConfig)
    # when a stage stops before its budget (``optimization.stopping``); not part of a
    # stage's identity, as the budgets are not: it changes how many trials run, not which
    stop: StopConfig = field(default_factory=StopConfig)

    def __post_init__(self) -> None:
        require(self.optimizer in OPTIMIZERS,
                f"optimizer: unknown optimizer {self.optimizer!r}, expected one of {list(OPTIMIZERS)}")
        require(self.seed >= 0, f"seed: must be a non-negative integer, got {self.seed!r}")
        require(self.keep_records in ("all", "returned", "none"),
                f"keep_records: expected 'all', 'returned' or 'none', got {self.keep_records!r}")
        require(self.recommend in ("model", "observed"),
                f"recommend: expected 'model' or 'observed', got {self.recommend!r}")
        require(not self.stage1.recentre or self.optimizer in ("bo", "random"),
                f"stage1.recentre: the {self.optimizer!r} engine takes only its own suggestions; "
                "re-centring needs 'bo' or 'random'")

    def with_budgets(self, stage1: int, stage2: int, push: int) -> OptimizationConfig:
        """This config with other trial budgets (ValueError for a budget <= 0)."""
        return dataclasses.replace(
            self, stage1=dataclasses.replace(self.stage1, budget=stage1),
            stage2=dataclasses.replace(self.stage2, budget=stage2),
            push=dataclasses.replace(self.push, budget=push))

    @property
    def budgets(self) -> tuple[int, int, int]:
        """Trials of stage 1, stage 2 and pushing (paper: 60, 50, 30)."""
        return (self.stage1.budget, self.stage2.budget, self.push.budget)

    def engine_options(self, optimizer: str | None = None, *,
                       stage: str | None = None) -> BoConfig | CmaConfig | TpeConfig | None:
        """The options section of ``optimizer`` (default: the configured one); None for random.

        With ``stage``, BO's ``penalty_level`` (unless set) becomes that stage's failure
        level −G_L e^{−1}: a failed trial (L = e^{−t/T} ≥ e^{−1} for t ≤ T, terms ≥ 0) never
        scores above it.
        """
        name = self.optimizer if optimizer is None else optimizer
        sections: dict[str, BoConfig | CmaConfig | TpeConfig] = {"bo": self.bo, "cma": self.cma,
                                                                  "tpe": self.tpe}
        options = sections.get(name)
        if stage is not None and isinstance(options, BoConfig) and options.penalty_level is None:
            cost = self.stage_cost(stage)
            options = dataclasses.replace(options, penalty_level=-cost.gain_penalty * math.exp(-1.0))
        return options

    def insertion_stage(self, stage: str) -> Stage1Config | Stage2Config:
        """The section of insertion stage ``stage`` (``stage1`` or ``stage2``)."""
        if stage not in ("stage1", "stage2"):
            raise ValueError(f"an insertion stage is stage1 or stage2, got {stage!r}")
        return self.stage1 if stage == "stage1" else self.stage2

    def stage_cost(self, stage: str) -> InsertionCostConfig | PushCostConfig:
        """The cost config a stage is scored with."""
        if stage not in STAGES:
            raise ValueError(f"stage must be one of {list(STAGES)}, got {stage!r}")
        return self.push_cost if stage == "push" else self.insertion_cost

    def stage_digest(self, stage: str) -> str:
        """SHA-256 of what determines one stage's trials, for its trial store's header.

        It covers the optimizer and its options, the stage's ranges and its cost, and leaves
        out the budgets (the suggestions do not depend on them, so a finished optimization
        can be extended), the push's confirmation plan and the seed (the store keeps that).
        """
        cost = self.stage_cost(stage)
        section = to_mapping(getattr(self, stage))
        section.pop("budget")
        # what a stage without a search by touch never uses stays out, so that the stores
        # of runs made before the search existed keep their identity
        for key in [k for k, v in section.items() if k.startswith("search_") and v is None]:
            section.pop(key)
        cost_map = to_mapping(cost)
        if cost_map.get("ez_test") == "first":  # as every store made before the choice
            cost_map.pop("ez_test")
        if cost_map.get("variant") == "paper":
            for key in _VERIFIED_ONLY:
                cost_map.pop(key, None)
        # how a stage's candidates are confirmed changes the confirmation's store (its
        # points), not the search's
        for key in ("confirm_candidates", "confirm_runs", "confirm_shift_m"):
            section.pop(key, None)
        if section.get("blocked_force_fraction", 0) is None:  # as every store made before it
            section.pop("blocked_force_fraction")
        if not section.get("recentre", True):  # as every store made before re-centring
            section.pop("recentre")
            section.pop("recentre_min_m")
        options = self.engine_options(stage=stage)
        payload = {"optimizer": self.optimizer, "stage": stage, "ranges": section,
                   "cost": cost_map,
                   "engine": None if options is None else to_mapping(options)}
        return config_digest(payload)


# the insertion cost's settings that only the verified J#2 reads
_VERIFIED_ONLY = ("variant", "gain_search", "ref_search_s", "gain_found", "ref_found_m")


def config_digest(payload: Any) -> str:
    """SHA-256 hex digest of a JSON-serialisable value, independent of key order."""
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def load_optimization_config(path: str | Path, *, table: str = "optimization") -> OptimizationConfig:
    """Read an ``OptimizationConfig`` from the ``[optimization]`` table of a TOML file."""
    return load_toml(OptimizationConfig, path, table=table)
