"""Skills: subtask plans, setpoint trajectories, trial records and the backend seam."""
