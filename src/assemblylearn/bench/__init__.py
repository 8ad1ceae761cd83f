"""Benchmarks of the package's speed targets (run by ``assemblylearn bench`` and benchmarks/)."""
