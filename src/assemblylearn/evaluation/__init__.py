"""Evaluation: run directories, executing skills over repetitions, metrics and reports."""
