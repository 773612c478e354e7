"""Errors a user can cause. The CLI prints the message and exits with code 2, no traceback.

Every message is one sentence that names the input (file, option) and says what to do.
This module is a leaf: every part of sffaudit may import it.
"""

from __future__ import annotations


class SffauditError(Exception):
    """Base class of every error caused by user input (bad path, bad file, bad option)."""

    exit_code: int = 2


class InputFileError(SffauditError):
    """A file is missing, unreadable, or not of the expected kind."""


class LogFormatError(InputFileError):
    """A recording is not MCAP, has the wrong schema version, or cannot be decoded."""


class TruncatedLogError(LogFormatError):
    """A recording ends before its first complete chunk, so nothing can be recovered."""


class InvalidStateError(SffauditError):
    """A state array holds NaN/inf or inconsistent shapes."""


class ConfigError(SffauditError):
    """A configuration value is out of range or an option name is unknown."""


class CheckpointError(InputFileError):
    """A predictor checkpoint is not a plain state_dict plus its JSON configuration."""


class OutputExistsError(SffauditError):
    """An output file exists and --force was not given."""


class OutputError(SffauditError):
    """An output cannot be written (disk full, permission, a path the OS refuses) or is being
    written by another process; nothing half-written is left."""
