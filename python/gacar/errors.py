"""Exceptions that gacar raises for problems a user can cause and fix."""


class GacarError(Exception):
    """Base class of gacar's own errors; the CLI prints them as one line."""


class GacarWarning(UserWarning):
    """Base class of gacar's warnings; the CLI prints them as one line."""
