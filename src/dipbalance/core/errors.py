"""Exceptions of the library and the workflow's jobs (standard library only).

Every expected failure has its own class, so that the workflow can report it in
one line (key, value, what is allowed; or the artifact and what to do) instead
of a traceback.
"""

from __future__ import annotations

__all__ = ["ArtifactError", "ConfigError", "RecordingError", "SimulationError"]


class ArtifactError(RuntimeError):
    """An artifact on disk is missing, truncated or corrupted."""


class ConfigError(ValueError):
    """A config value is not allowed; the message names the key, the value and what is allowed."""


class SimulationError(RuntimeError):
    """A trial's state became non-finite or left the configured angle bound."""


class RecordingError(ValueError):
    """A force-plate recording cannot be analysed; the message names the file (and row or time),
    the value and what is allowed."""
