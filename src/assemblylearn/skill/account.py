"""``SearchAccount``: what the search by touch measured and decided in one insertion.

Every field comes from the robot's own measurements (its TCP pose, its setpoint, the force
estimate, time). It travels in the insertion's record as ``summary["search"]`` (its JSON
form, which the record's file and the trial journal keep); ``SearchAccount.of(record)`` reads
it back. Costs, executions and figures read the account, never the dict.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from assemblylearn.seam.record import TrialRecord

SUMMARY_KEY = "search"


@dataclass(kw_only=True)
class SearchAccount:
    """One search, as it went (see ``skill.search``).

    expected_top_z_m: where the learned insertion puts the shaft's top [m].
    planned_xy_m: the insertion's final setpoint in x, y [m].
    contact: how the descent ended: ``above``, ``shaft top``, ``shaft top, not found``,
        ``none`` or ``lower surface``; "" before the descent stopped or ended.
    stop_height_m, lower_surface_m: where the descent stopped, and the lower surface beside
        the shaft, relative to the expected top [m].
    search_time_s: time on the shaft's top (spirals, sweeps, re-centring) [s].
    paths_xy_m: each spiral: its centre and its TCP path in x, y (thinned).
    falls, fell_at_xy_m: how often, and where, the gear slid off the shaft's top.
    probe_moved_m, probe_end_s, engaged: the engagement probe: how far each move went [m],
        when it ended [s], and whether every move was blocked.
    found_xy_m: where the gear went onto the shaft (engaged), in x, y [m].
    found_dpsi_rad: the TCP's rotation about z there, less the insertion's final setpoint's
        (engaged): on the shaft, the hole's turn within its clearance [rad].
    phases: the plans run, each ``{"phase", "t0_s", "t1_s"}`` on the joined record's time.
    """

    expected_top_z_m: float | None = None
    planned_xy_m: list[float] | None = None
    contact: str = ""
    stop_height_m: float | None = None
    lower_surface_m: float | None = None
    search_time_s: float = 0.0
    paths_xy_m: list[dict[str, Any]] = field(default_factory=list)
    falls: int = 0
    fell_at_xy_m: list[list[float]] = field(default_factory=list)
    probe_moved_m: list[float] | None = None
    probe_end_s: float | None = None
    engaged: bool | None = None
    found_xy_m: list[float] | None = None
    found_dpsi_rad: float | None = None
    phases: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """The JSON form; what is not known (None, an empty list of falls) is left out."""
        out = dataclasses.asdict(self)
        return {k: v for k, v in out.items()
                if v is not None and not (k == "fell_at_xy_m" and not v)}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> SearchAccount:
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})

    @classmethod
    def of(cls, record: TrialRecord) -> SearchAccount | None:
        """The account in an insertion's record, or None if it did not search."""
        data = record.summary.get(SUMMARY_KEY) if isinstance(record.summary, dict) else None
        return cls.from_json(data) if isinstance(data, dict) else None
