"""The simulated cells (``seam.cell``'s protocols on the ``Simulator``)."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
from numpy.typing import NDArray

from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.loader import Scenario
from assemblylearn.seam.backend import Backend
from assemblylearn.seam.cell import Verdict, return_time_s
from assemblylearn.seam.record import TrialRecord
from assemblylearn.sim.simulator import Simulator

FloatArray = NDArray[np.float64]


class SimTrialCell:
    """The simulated cell at a subject's optimization layout. Each pushing trial meets the
    installed gear at a tooth phase drawn from its parameters, as a real cell leaves it
    wherever the last push turned it (so that a resumed trial sees the same phase)."""

    def __init__(self, scenario: Scenario, layout: Layout) -> None:
        self.sim = Simulator(scenario.sim_config(), layout)
        self.backend: Backend = self.sim
        self.pitch_rad = scenario.tooth_pitch_rad
        self.layout = dataclasses.asdict(layout)
        self.return_time_s = return_time_s()  # what an arm's return would take

    def prepare(self, start_pos: FloatArray, start_quat: FloatArray) -> None:
        """The simulated arm starts at the layout's start pose."""

    def checkpoint(self) -> object:
        return self.sim.snapshot()

    def restore(self, token: object) -> None:
        self.sim.restore(token)  # type: ignore[arg-type]

    def before_push(self, params: dict[str, float]) -> None:
        self.sim.set_tooth_phase(phase_of(params, self.pitch_rad))

    def redraw(self, params: dict[str, float], draw: int) -> None:
        self.sim.set_tooth_phase(phase_of({**params, "draw": float(draw)}, self.pitch_rad))


def phase_of(params: dict[str, float], pitch_rad: float) -> float:
    """A tooth phase in [-pitch/2, pitch/2) that depends only on the trial's parameters."""
    text = ",".join(f"{k}={params[k]!r}" for k in sorted(params))
    u = int(hashlib.sha256(text.encode()).hexdigest()[:12], 16) / 16**12
    return (u - 0.5) * pitch_rad


class SimCell:
    """The simulated cell of one subject of a scenario: each repetition a fresh simulator at
    the protocol's execution layout (the parts re-placed, unknown to the robot), judged by the
    simulator's monitors (seated, meshed, no safety stop)."""

    name = "sim"

    def __init__(self, scenario: Scenario, *, seed: int, subject: int) -> None:
        self.scenario, self.seed, self.subject = scenario, seed, subject

    def start_repetition(self, rep: int, start_pos: FloatArray, start_quat: FloatArray
                         ) -> tuple[Backend, dict[str, float]]:
        layout = self.scenario.execution_layout(self.seed, self.subject, rep)
        return Simulator(self.scenario.sim_config(), layout), dataclasses.asdict(layout)

    def judge(self, records: list[TrialRecord], n_subtasks: int) -> Verdict:
        """Assembled: every subtask ran and the last left the gear seated and meshed with
        no reflex. Why not: the first subtask that failed (a simulator's verdict on an
        earlier subtask does not stop the sequence, as it would not on the arm)."""
        last = records[-1]
        final = last.truth.final if last.truth is not None else {}
        ok = (len(records) == n_subtasks and last.succeeded
              and bool(final.get("seated")) and bool(final.get("meshed")))
        if ok:
            return Verdict(success=True)
        first = next((r for r in records if not r.succeeded), last)
        return Verdict.failed(first)
