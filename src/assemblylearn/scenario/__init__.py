"""Scenarios as data, free of MuJoCo and of any backend: the scene's description, layouts
and their uncertainty, control, monitors and reflexes, the scripted trial, the search, the
optimization's overrides; TOML loading with ``base =`` inheritance (``loader``). ``sim`` and
``franka`` both read them."""
