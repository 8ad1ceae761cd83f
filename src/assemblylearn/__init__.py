"""assemblylearn: sensorless assembly learning from demonstrations, optimized by BO.

A torque-controlled arm without a force/torque sensor learns an assembly (a gear
onto a square shaft, meshed with an installed gear) from a few kinesthetic
demonstrations and then tunes it by Bayesian optimization. The embedded backend is
a MuJoCo simulation of a Franka Emika Panda at 1 kHz.
"""

import os as _os

__version__ = "0.1.0"

# Offscreen rendering: with no display, MuJoCo needs OSMesa; set it before mujoco loads.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "osmesa"
