"""The simulated cell: gearbox scene, layouts, the 1 kHz simulator, monitors, backend."""
