"""How reliably the search by touch takes the hole across the tunable values' corners.

    .venv/bin/python benchmarks/search_grid.py [--json]

The scripted skill is taught at the nominal layout and run with its setpoints moved, so
that the robot meets the shaft that far from where it was taught (as ``relocated`` does),
on a grid of offsets (8 and 25 mm along -x, 0 and 20 mm across), psi errors (-2.9° and 4°)
and the search's press (2.5 and 4 N) and path speed (20 and 60 mm/s), with the smallest psi
sweep ``relocated`` lets the optimizer choose (2°): 32 searches. It prints, per search,
whether the gear engaged, how often it fell off the shaft's top and the search's time, and
in all the failures, the falls and the searches that took the hole where they first met it.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import statistics

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from assemblylearn.scenario.loader import load_scenario
from assemblylearn.scenario.search import SearchConfig, SearchParameters
from assemblylearn.sim.scripted import scripted_plans
from assemblylearn.sim.simulator import Simulator
from assemblylearn.skill.account import SearchAccount
from assemblylearn.skill.nominal import nominal_from_plans
from assemblylearn.skill.skill import Skill, SubtaskParameters, run_skill

OFFSETS_MM = ((-8.0, 0.0), (-8.0, 20.0), (-25.0, 0.0), (-25.0, 20.0))
PSI_DEG = (-2.9, 4.0)
PRESS_N = (2.5, 4.0)
SPEED_M_S = (0.02, 0.06)
SWEEP_DEG = 2.0


@dataclasses.dataclass(frozen=True)
class Search:
    press_n: float
    speed_m_s: float
    dpsi_deg: float
    dx_mm: float
    dy_mm: float
    engaged: bool
    falls: int
    search_time_s: float
    reason: str


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    sc = load_scenario("paper")
    sim = Simulator(sc.sim_config(), sc.layout.nominal())
    nominal = nominal_from_plans(scripted_plans(sim, sc.trial))
    cases = list(itertools.product(PRESS_N, SPEED_M_S, PSI_DEG, OFFSETS_MM))
    rows: list[Search] = []
    with Progress(console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("searches", total=len(cases))
        for press, speed, dpsi, (dx, dy) in cases:
            search = SearchConfig(enabled=True, defaults=SearchParameters(
                press_n=press, speed_m_s=speed, psi_sweep_rad=math.radians(SWEEP_DEG)))
            p = SubtaskParameters(dx_m=dx / 1000, dy_m=dy / 1000, dpsi_rad=math.radians(dpsi))
            skill = Skill(nominal=nominal, parameters={"approach": p, "insert": p, "push": p},
                          search=search)
            sim.reset()
            rec = run_skill(skill, sim, default_stiffness=sc.control.stiffness(),
                            subtasks=["approach", "insert"])[-1]
            acct = SearchAccount.of(rec)
            rows.append(Search(press_n=press, speed_m_s=speed, dpsi_deg=dpsi, dx_mm=dx,
                               dy_mm=dy, engaged=bool(rec.succeeded and acct and acct.engaged),
                               falls=0 if acct is None else acct.falls,
                               search_time_s=0.0 if acct is None else acct.search_time_s,
                               reason=rec.reason))
            bar.advance(task)
    failed = sum(not r.engaged for r in rows)
    falls = sum(r.falls for r in rows)
    first = sum(r.engaged and r.falls == 0 for r in rows)
    median_s = statistics.median(r.search_time_s for r in rows)
    summary = {"searches": len(rows), "failed": failed, "falls": falls, "first_meeting": first,
               "median_search_time_s": median_s,
               "cases": [dataclasses.asdict(r) for r in rows]}
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    table = Table(title=f"search by touch, psi sweep {SWEEP_DEG:g}°")
    for col in ("press [N]", "speed [mm/s]", "ψ error [°]", "offset [mm]", "engaged", "falls",
                "search [s]"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(f"{r.press_n:g}", f"{1000 * r.speed_m_s:g}", f"{r.dpsi_deg:g}",
                      f"{r.dx_mm:g}, {r.dy_mm:g}", "yes" if r.engaged else "no",
                      str(r.falls), f"{r.search_time_s:.1f}")
    console = Console()
    console.print(table)
    console.print(f"{failed} of {len(rows)} searches failed; {falls} falls off the top; "
                  f"{first} took the hole where they first met it; "
                  f"median search {median_s:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
