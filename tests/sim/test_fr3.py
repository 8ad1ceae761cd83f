"""The FR3 in the simulator: its own limits and inertials on the Panda's kinematics, in
the truth and in the controller's model, and the gear assembles with it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from assemblylearn.robot.panda import FR3_DQ_MAX_RAD_S, FR3_Q_MAX_RAD, FR3_Q_MIN_RAD, arm_spec
from assemblylearn.sim.scripted import run_scripted_trial
from assemblylearn.sim.simulator import Simulator


def test_the_fr3_model_carries_its_own_facts(paper) -> None:
    fr3 = dataclasses.replace(paper, robot="fr3")
    sim = Simulator(fr3.sim_config(), fr3.sample_layout(1))
    assert np.allclose(sim.model.jnt_range[:7], np.column_stack([FR3_Q_MIN_RAD, FR3_Q_MAX_RAD]))
    truth = [float(sim.model.body_mass[sim.model.body(f"link{i}").id]) for i in range(1, 8)]
    believed = [float(sim.ctrl_model.body_mass[sim.ctrl_model.body(f"link{i}").id])
                for i in range(1, 8)]
    assert truth == pytest.approx([2.92747, 2.93554, 2.2449, 2.6156, 2.32712, 1.81704, 0.627143])
    assert believed == pytest.approx(truth)  # the controller's model is an FR3 too
    assert np.array_equal(arm_spec("fr3").dq_max_rad_s, FR3_DQ_MAX_RAD_S)
    with pytest.raises(ValueError, match="robot must be 'panda' or 'fr3'"):
        dataclasses.replace(paper, robot="ur5")


@pytest.mark.slow
def test_the_scripted_assembly_succeeds_with_an_fr3(paper) -> None:
    fr3 = dataclasses.replace(paper, robot="fr3")
    summary, _ = run_scripted_trial(Simulator(fr3.sim_config(), fr3.sample_layout(1)), fr3.trial)
    assert summary["status"] == "success" and summary["seated"] and summary["meshed"]
