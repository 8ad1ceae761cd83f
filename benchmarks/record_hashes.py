"""SHA-256 of scripted trials' records: a refactor that must not change the physics keeps them.

    .venv/bin/python benchmarks/record_hashes.py [--json]

Each line is one scripted assembly (scenario, control law, taught offset): the hash of every
record's arrays, status, reason, failure kind and the simulator's truth, in order. Run it
before and after a change that claims to keep behaviour and compare the output.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math

import numpy as np

from assemblylearn.scenario.loader import load_scenario
from assemblylearn.seam.record import TrialRecord
from assemblylearn.sim.scripted import run_scripted_trial
from assemblylearn.sim.simulator import Simulator

CASES = (  # (scenario, law, taught offset dx [m], dy [m], dpsi [deg])
    ("paper", "shaped", 0.0, 0.0, 0.0),
    ("paper", "franka", 0.0, 0.0, 0.0),
    ("paper", "shaped", 0.0015, -0.001, 1.0),
    ("paper", "shaped", 0.004, 0.0, 0.0),
    ("relocated", "shaped", 0.0, 0.0, 0.0),
)


def record_digest(records: list[TrialRecord]) -> str:
    h = hashlib.sha256()
    for r in records:
        for name in ("t", "x_pos", "x_quat", "xd_pos", "xd_quat", "f_hat", "tau", "q", "dq"):
            h.update(np.ascontiguousarray(getattr(r, name)).tobytes())
        h.update(f"{r.subtask}|{r.status}|{r.reason}|{r.failure_time_s}|"
                 f"{r.failure_kind}".encode())
        if r.truth is not None:
            for name in ("q_scene", "engagement_m", "axis_error_m", "phase_error_rad"):
                h.update(np.ascontiguousarray(getattr(r.truth, name)).tobytes())
            h.update(json.dumps(r.truth.final, sort_keys=True, default=str).encode())
    return h.hexdigest()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out = {}
    for name, law, dx, dy, dpsi in CASES:
        sc = load_scenario(name)
        sim = Simulator(sc.sim_config(), sc.layout.nominal())
        summary, records = run_scripted_trial(sim, sc.trial, taught_dx_m=dx, taught_dy_m=dy,
                                              taught_dpsi_rad=math.radians(dpsi), law=law)
        key = f"{name} {law} dx={dx * 1e3:+.1f}mm dy={dy * 1e3:+.1f}mm dpsi={dpsi:+.1f}deg"
        out[key] = f"{summary['status']:7s} {record_digest(records)[:16]}"
        if not args.json:
            print(f"{key:52s} {out[key]}", flush=True)
    if args.json:
        print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
