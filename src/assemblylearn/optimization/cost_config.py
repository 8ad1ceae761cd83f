"""The costs' settings: J#2 (``InsertionCostConfig``) and J#3 (``PushCostConfig``), their
gains, reference scales and failure tests (``optimization.costs`` computes them)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from assemblylearn.config import require, require_non_negative, require_positive

EZ_TESTS = ("held", "first")  # see InsertionCostConfig.ez_test


def _check_ez_test(value: str) -> None:
    require(value in EZ_TESTS, f"ez_test: expected one of {list(EZ_TESTS)}, got {value!r}")


@dataclass(frozen=True, kw_only=True)
class InsertionCostConfig:
    """J#2 = −(G_xy e_xy/s_xy + G_z e_z/s_z + G_ψ e_ψ/s_ψ + G_f e_f/s_f + G_L L) (eqs. 2–8).

    gain_*: the unitless gains G.
    ref_xy_m: 2.5 mm, the capture radius of the chamfered hole: a lateral tracking error
        of that size means the gear is being pushed sideways by the shaft.
    ref_z_m: the e_z threshold, so that the term is at most 1 on a trial that did not fail.
    ref_psi_deg: 5°, the half-width of stage 1's ψ range.
    ref_f_n: 40 N, the estimated force at which the robot's safety stop fires.
    ez_threshold_m: ē_z; 5 mm is half the 10 mm engagement the insertion aims at, so a gear
        resting on the shaft top (e_z ≈ the engagement depth) fails while the tracking lag
        of free motion (≈ 1 mm) does not.
    ez_test: when e_z over ē_z fails a trial (``EZ_TESTS``). ``held``: e_z stays over ē_z
        from some time to the end of what the robot ran, so that its TCP ended held off its
        setpoint (the gear on the shaft's top, jammed); the failure time is when it went over
        for good. A gear that hangs at the mouth for a moment and then slides on is not a
        failure (its lag still counts in the e_z term). Given where the taught insertions
        ended (``insertion_cost(home_z_m=)``, the learned x_f#2), a TCP held off its setpoint
        fails only if it ended more than ē_z above that height: an insertion whose setpoint
        lies deeper than the parts let the gear go (stage 2 tunes the depth) rests engaged on
        what is below, 3–5 mm deeper than taught, e_z 5–9 mm; one on the shaft's top ends
        11–12 mm above it. ``first``: the first sample over ē_z fails it, eq. 8 as written; it
        fails engaged insertions whose e_z peaked at 5.2–6.0 mm mid-way and ended at 0.0–0.4
        mm (4 of 15 nominal insertions of a seed no constant was chosen on).
    subtask_time_s: T#2, the target subtask time in L = e^{−t/T} [s].
    gain_penalty: 20 puts every failure (L ≥ e^{−1}, so G_L L ≥ 7.4) below a successful
        trial whose four terms are at their reference scales (4).
    variant: ``paper``: J#2 as eqs. 2–8 write it; an insertion that searched by touch is
        scored on all it ran, and its engagement probe's verdict is not read (a trial whose
        search gave up is a failure, as a timeout is). ``verified``: the probe's verdict
        counts: a free probe is a failure the robot sees at the probe; J#2 gains the terms
        G_s b(t_s / s_s) of the search's time t_s and G_d b(d / s_d) of the distance d from the
        insertion's final setpoint to where the probe found the gear on the shaft (its axis,
        within the clearance), so that the optimizer moves the setpoint to where the search
        ends: d grows like a cone around the shaft, a gradient blind offsets never have
        (the search time grows in steps, with the spiral's turns and a fall off the top);
        L is taken on the time outside the search, and the e_z test and the four error
        terms leave out the search's pressing phases (spiral, sweep), where the setpoint
        lies under a surface and the arm is compliant on purpose. b(x) = 1.5 tanh(x / 1.5)
        (``costs.bounded``) keeps both terms under 1.5, so that a success scores above
        every failure. Without a search both variants are the paper's.
    gain_search, ref_search_s: G_s and s_s. 10 s: a search of that length costs as much as
        each other term at its reference scale.
    gain_found, ref_found_m: G_d and s_d. 10 mm: a setpoint a third of the relocated box
        (±30 mm) off costs as much as each other term at its reference scale; 30 mm off (3)
        stays above a failure (G_L e^{−1} ≈ 7.4).
    """

    gain_xy: float = 1.0
    gain_z: float = 1.0
    gain_psi: float = 1.0
    gain_f: float = 1.0
    gain_penalty: float = 20.0
    ref_xy_m: float = 0.0025
    ref_z_m: float = 0.005
    ref_psi_deg: float = 5.0
    ref_f_n: float = 40.0
    ez_threshold_m: float = 0.005
    ez_test: str = "held"
    subtask_time_s: float = 4.0
    variant: str = "paper"
    gain_search: float = 1.0
    ref_search_s: float = 10.0
    gain_found: float = 1.0
    ref_found_m: float = 0.01

    def __post_init__(self) -> None:
        for name in ("gain_xy", "gain_z", "gain_psi", "gain_f", "gain_penalty", "gain_search",
                     "gain_found"):
            require_non_negative(name, getattr(self, name))
        for name in ("ref_xy_m", "ref_z_m", "ref_psi_deg", "ref_f_n", "ez_threshold_m",
                     "subtask_time_s", "ref_search_s", "ref_found_m"):
            require_positive(name, getattr(self, name))
        require(self.variant in ("paper", "verified"),
                f"variant: expected 'paper' or 'verified', got {self.variant!r}")
        _check_ez_test(self.ez_test)


@dataclass(frozen=True, kw_only=True)
class PushCostConfig:
    """J#3 = −(G_z e_z/s_z + G_ψ e_ψ/s_ψ + G_f e_f/s_f + G_L L) (eqs. 9–10).

    force_n: the pressing force |f_z^d| the assembly needs (docs/design.md: 15 N), downward. In the
        convention of f̂ = K (x_d − x) (the force the robot applies) pressing down is a
        negative f̂_z, so the reference is f_z^d = −force_n and e_f = max |f_z^d − f̂_z|.
    ref_z_m: the e_z threshold, as for the insertion.
    ref_psi_deg: 5°, as for the insertion.
    ref_f_n: the pressing force: a trial that never presses scores e_f/s_f = 1.
    force_window_s: e_f is the maximum over the samples from the first one at which the
        robot pressed with at least ``force_n`` (or, if it never did or did so only late,
        from ``force_window_s`` before the end) to the end of what it ran (its failure, if it
        failed); 0 with no press takes the last sample alone. Every push starts out of
        contact with f̂_z ≈ 0, so over the whole subtask, eq. 10 read literally, e_f ≥ |f_z^d|
        for every trial and the term could neither ask for the reference force, which is what
        the paper wants of it ("making the robot apply a reference force"), nor see an
        overshoot up to 2 |f_z^d|; from the first press on it sees both.
    home_tolerance_m: a push that ends with the TCP higher than the taught pushes ended by
        more than this is a failure the robot sees ("not home"); 0 turns the test off (the
        paper's J#3 as written). 0.6 mm: the cell judges a gear seated within 1 mm of the
        seat, and the taught pushes themselves ended up to 0.35 mm above it (the 15
        subjects of `paper`), so a push the robot sees home is one the cell sees seated.
        With 1 mm, pushes stuck 1.0-1.1 mm above the seat (a soft K_z that stopped pressing)
        passed as successes (3 pushing trials of 15 subjects, `paper` seed 2, caps 8, 6, 4).
    home_window_s: the final height is the median of the TCP height over this last time.
    ez_test: as for the insertion.
    """

    gain_z: float = 1.0
    gain_psi: float = 1.0
    gain_f: float = 1.0
    gain_penalty: float = 20.0
    force_n: float = 15.0
    ref_z_m: float = 0.025
    ref_psi_deg: float = 5.0
    ref_f_n: float = 15.0
    force_window_s: float = 1.0
    ez_threshold_m: float = 0.025
    subtask_time_s: float = 8.0
    home_tolerance_m: float = 0.0006
    home_window_s: float = 0.1
    ez_test: str = "held"

    def __post_init__(self) -> None:
        for name in ("gain_z", "gain_psi", "gain_f", "gain_penalty"):
            require_non_negative(name, getattr(self, name))
        for name in ("force_n", "ref_z_m", "ref_psi_deg", "ref_f_n", "ez_threshold_m",
                     "subtask_time_s"):
            require_positive(name, getattr(self, name))
        _check_ez_test(self.ez_test)
        require(self.force_window_s >= 0,
                f"force_window_s must be >= 0 (0: the whole subtask), got {self.force_window_s}")
        require(math.isfinite(self.home_tolerance_m) and self.home_tolerance_m >= 0,
                f"home_tolerance_m must be >= 0 (0: no test), got {self.home_tolerance_m}")
        require_positive("home_window_s", self.home_window_s)

    @property
    def reference_force_z_n(self) -> float:
        """f_z^d in f̂'s sign convention [N]: negative, the robot presses down."""
        return -self.force_n
