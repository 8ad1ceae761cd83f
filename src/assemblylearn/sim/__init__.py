"""The simulated cell in MuJoCo: the gearbox scene, the 1 kHz simulator and its monitors,
the simulated cells and teacher. A ``Backend``, peer of ``franka``."""
