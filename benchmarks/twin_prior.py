"""The twin's prior on the served cell: robot trials and successes of an optimization on
`sim serve`'s cell, with and without the simulated twin's optimized skill.

    .venv/bin/python benchmarks/twin_prior.py [--reps 10] [--opt-scenario paper-fast] [--json]

The served cell is franky-sim's FR3 through pylibfranka (`sim serve --scenario paper-fr3`),
a reality gap of its own: 1.14 N·m of joint friction against our simulator's 0.3, and a lag
of about 1.2 mm in free descent. The skill is the scripted one, taught at the nominal
layout, where the served cell's parts stand. The twin is our simulator's FR3 cell at that
layout, optimized under ``--opt-scenario``'s [optimization] (caps and stopping rule). On the
served cell the same optimization runs twice, without a prior and with the twin's skill as
each stage's first trial (``optimize --prior-from``), and each optimized skill is executed
``--reps`` times there, an operator judging each repetition from the cell's truth file (the
gear seated and meshed). It prints the served-cell trials each spent and the successes.
"""

from __future__ import annotations

import argparse
import json
import secrets
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from assemblylearn.config import from_mapping
from assemblylearn.evaluation.execute import execute_skill
from assemblylearn.evaluation.optimize_skill import optimize_subject
from assemblylearn.franka.cells import FrankaCell, FrankaTrialCell, franka_backend
from assemblylearn.optimization.config import OptimizationConfig
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.sim.cells import SimTrialCell
from assemblylearn.sim.scripted import scripted_plans
from assemblylearn.sim.simulator import Simulator
from assemblylearn.skill.nominal import nominal_from_plans
from assemblylearn.skill.skill import Skill
from assemblylearn.workers import stop_process

SERVED = "paper-fr3"


def serve(ip: str, truth: Path) -> subprocess.Popen[str]:
    """`sim serve` on ``ip`` (loopback), once it accepts clients; its output into a log."""
    log = truth.with_name("server.log")
    with log.open("w") as out:
        proc = subprocess.Popen([sys.executable, "-m", "assemblylearn.cli.app", "sim", "serve",
                                 "--hostname", ip, "--scenario", SERVED, "--truth", str(truth)],
                                stdout=out, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if "Connect to the server" in log.read_text():
            return proc
        time.sleep(0.1)
    stop_process(proc)
    raise RuntimeError(f"sim serve did not start: {log.read_text()[-2000:]}")


def on_served_cell(sc: Any, nominal: Any, cfg: OptimizationConfig, twin: Any, reps: int,
                   work: Path) -> dict[str, Any]:
    """One optimization on a fresh served cell and its skill's executions there."""
    work.mkdir(parents=True)
    truth = work / "truth.json"
    ip = f"127.{secrets.randbelow(250) + 1}.{secrets.randbelow(250) + 1}.{secrets.randbelow(250) + 1}"
    proc = serve(ip, truth)

    def operator(question: str) -> str:
        if "[y/n]" not in question:
            return ""
        time.sleep(0.3)  # the truth file is rewritten every 0.1 s
        seen = json.loads(truth.read_text())
        return "y" if seen["seated"] and seen["meshed"] else "n"

    try:
        robot = franka_backend(ip, sc)
        t0 = time.perf_counter()
        res = optimize_subject(sc, nominal, seed=0, subject=0, cfg=cfg, directory=work / "opt",
                               cell=FrankaTrialCell(robot, move_s=2.0), twin=twin)
        wall = time.perf_counter() - t0
        ex = execute_skill(sc, Skill(nominal=nominal, parameters=res.parameters), seed=0,
                           subject=0, reps=reps, cell=FrankaCell(robot, ask=operator, move_s=3.0))
    finally:
        stop_process(proc)
    return {"trials": res.trials, "per_stage": {s: len(v.values) for s, v in res.stages.items()},
            "stopped": {s: v.stopped for s, v in res.stages.items() if v.stopped},
            "robot_minutes": round(res.robot_time_s / 60, 2), "wall_s": round(wall, 1),
            "successes": ex.successes, "reps": reps, "failures": ex.failure_reasons,
            "first_trial": {s: len(v.values) > 0 and not v.penalized[0]
                            for s, v in res.stages.items()}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--opt-scenario", default="paper-fast",
                    help="the scenario whose [optimization] (caps, stopping rule) both runs use")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    sc = load_scenario(SERVED)
    cfg = from_mapping(OptimizationConfig, load_scenario(args.opt_scenario).optimization,
                       source=f"scenario {args.opt_scenario!r} [optimization]")
    nominal = nominal_from_plans(scripted_plans(Simulator(sc.sim_config(), sc.layout.nominal()),
                                                sc.trial))
    work = Path(tempfile.mkdtemp(prefix="twin-prior-"))
    twin = optimize_subject(sc, nominal, seed=0, subject=0, cfg=cfg, directory=work / "twin",
                            cell=SimTrialCell(sc, sc.layout.nominal()))
    out: dict[str, Any] = {"twin_trials": twin.trials,
                           "without": on_served_cell(sc, nominal, cfg, None, args.reps,
                                                     work / "without"),
                           "with_twin": on_served_cell(sc, nominal, cfg, twin.parameters,
                                                       args.reps, work / "with")}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    table = Table(title=f"served cell ({SERVED}), optimization of {args.opt_scenario}")
    for col in ("prior", "served trials", "per stage", "robot min", "successes"):
        table.add_column(col)
    for name in ("without", "with_twin"):
        r = out[name]
        table.add_row(name, str(r["trials"]), str(r["per_stage"]), f"{r['robot_minutes']:.1f}",
                      f"{r['successes']}/{r['reps']}")
    Console().print(table)
    print(f"the twin spent {twin.trials} simulated trials")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
