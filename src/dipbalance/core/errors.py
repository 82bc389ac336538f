"""Exceptions of the library and the workflow's jobs (standard library only).

Every expected failure has its own class, so that the workflow can report it in
one line (key, value, what is allowed; or the artifact and what to do) instead
of a traceback.
"""

from __future__ import annotations

import contextlib
import errno
from collections.abc import Iterator

__all__ = ["ArtifactError", "ConfigError", "RecordingError", "SimulationError", "NO_SPACE", "writing_artifact"]


class ArtifactError(RuntimeError):
    """An artifact on disk is missing, truncated or corrupted."""


class ConfigError(ValueError):
    """A config value is not allowed; the message names the key, the value and what is allowed."""


class SimulationError(RuntimeError):
    """A trial's state became non-finite or left the configured angle bound."""


class RecordingError(ValueError):
    """A force-plate recording cannot be analysed; the message names the file (and row or time),
    the value and what is allowed."""


#: What a write to a full file system fails with (``OSError.errno``), and how the message says it.
NO_SPACE = {errno.ENOSPC: "no space left on device", errno.EDQUOT: "disk quota exceeded, no space left for this user"}


@contextlib.contextmanager
def writing_artifact(path) -> Iterator[None]:
    """Around the writing of the artifact ``path``: an ``OSError`` of a full file system (:data:`NO_SPACE`)
    raised in the body becomes one line, :class:`ArtifactError` naming ``path``; any other exception passes.
    The writers (``dipbalance.io.atomic_path``, ``dipbalance.plots.style.save_figure``) remove their
    temporary file whatever the failure, so the message can say that nothing partial is left."""
    try:
        yield
    except OSError as e:
        reason = NO_SPACE.get(e.errno)
        if reason is None:
            raise
        raise ArtifactError(
            f"cannot write artifact {path}: {reason}; nothing partial was kept. "
            f"Free space on its file system and rerun the workflow."
        ) from None
