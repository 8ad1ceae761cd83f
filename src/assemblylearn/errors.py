"""The project's exception hierarchy: every user-facing error says what and where."""

from __future__ import annotations


class AssemblyLearnError(Exception):
    """Base of every error this package raises on purpose."""


class ConfigError(AssemblyLearnError, ValueError):
    """A configuration file or value is wrong; the message names file, field and value.
    A ValueError too: the configs' own checks (``config.require``) raise it."""


class LayoutError(AssemblyLearnError):
    """A gearbox layout cannot be used (for instance, out of the arm's reach)."""


class RecordError(AssemblyLearnError):
    """A stored record (HDF5 file) is missing, malformed or of another schema version."""


class RenderError(AssemblyLearnError):
    """Offscreen rendering is not available on this machine."""


class DemonstrationError(AssemblyLearnError):
    """A demonstration (or the file it came from) is malformed; says file, row, field."""


class LearningError(AssemblyLearnError):
    """Demonstrations cannot be learned from (too few, too short, unequal rates, NaN, ...)."""


class OptimizationError(AssemblyLearnError):
    """An optimization cannot start or go on: bad space or budget, unknown optimizer, or a
    trial store that belongs to another run or is damaged; the message says which and where."""


class MotionError(AssemblyLearnError):
    """A move between trials (to a skill's start, back to a subtask's start) was stopped by a
    reflex: the robot is not where the next trial needs it."""
