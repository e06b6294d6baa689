"""User-facing error types: the CLI turns these into a one-line message and exit code 2."""

from __future__ import annotations


class UserInputError(ValueError):
    """A mistake in what the user supplied (a config value, a file, an argument), not a bug."""


class ConfigError(UserInputError):
    """A configuration field holds a value outside its allowed range."""


class DatasetError(UserInputError):
    """A labelled-video directory or file is missing, unreadable or inconsistent."""
