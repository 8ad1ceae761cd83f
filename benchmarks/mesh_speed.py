"""The mesh path's speed beside the primitive path's, in one run on one core.

    .venv/bin/python benchmarks/mesh_speed.py [--repeats 3] [--json]

Runs the scripted assembly (approach, insertion, push; the ``shaped`` law at 1 kHz) of the
gearbox from its primitives (``paper``), of the same gearbox exported as meshes (its gear a
disc with the square hole, its shaft; ``partgen.write_gearbox_task``), of it exported with
its pin teeth, the shaft on its bearing and the installed gear as the partner on its hinge
(``teeth=True``), and of the packaged
peg tasks, interleaved run by run, and prints each one's real-time factor in contact, its
physics floor and its contact real-time factor over the primitives' (medians over the
repeats; the ratios are paired run by run).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path
from typing import Any

from assemblylearn.bench.sim import _one_run
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.sim import partgen
from assemblylearn.sim.simulator import Simulator


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    paper = load_scenario("paper")
    with tempfile.TemporaryDirectory() as tmp:
        cases = {"paper (primitives)": paper,
                 "gearbox as meshes": load_scenario(
                     partgen.write_gearbox_task(paper.scene, Path(tmp))),
                 "gearbox, teeth, partner": load_scenario(
                     partgen.write_gearbox_task(paper.scene, Path(tmp), teeth=True)),
                 "round-peg": load_scenario("round-peg"),
                 "keyed-peg": load_scenario("keyed-peg")}
        for sc in cases.values():  # decompositions, measurements and the loop's compile
            Simulator(sc.sim_config(), sc.layout.nominal())
        runs: dict[str, list[dict[str, float]]] = {k: [] for k in cases}
        for _ in range(args.repeats):
            for name, sc in cases.items():
                runs[name].append(_one_run(sc, 0, "shaped"))
    base = runs["paper (primitives)"]
    out: dict[str, Any] = {}
    for name, rs in runs.items():
        out[name] = {
            "rtf_contact": statistics.median(r["rtf_contact"] for r in rs),
            "rtf_floor_contact": statistics.median(r["rtf_floor_contact"] for r in rs),
            "physics_us_contact": statistics.median(r["physics_us_contact"] for r in rs),
            "over_primitives": statistics.median(r["rtf_contact"] / b["rtf_contact"]
                                                 for r, b in zip(rs, base, strict=True)),
            "failed": any(r.get("failed") for r in rs),
        }
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print(f"{'cell':<24} {'RTF contact':>12} {'floor':>8} {'physics µs':>11} {'÷ primitives':>13}")
    for name, r in out.items():
        flag = "  (a subtask failed)" if r["failed"] else ""
        print(f"{name:<24} {r['rtf_contact']:>11.1f}× {r['rtf_floor_contact']:>7.1f}× "
              f"{r['physics_us_contact']:>11.1f} {r['over_primitives']:>13.2f}{flag}")


if __name__ == "__main__":
    main()
