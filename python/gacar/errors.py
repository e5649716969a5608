"""Exceptions that gacar raises for problems a user can cause and fix, and its warnings:
every one defined here, once, and imported where it is raised. The CLI prints any of them
as one line (exit 2); those that are also ``ValueError`` keep what code that caught them
as ``ValueError`` expects."""


def install_hint(extra: str) -> str:
    """How to install the extra ``extra`` (say ``"cmaes"``), from PyPI and from a clone of
    the repository, for the line that says a library is missing."""
    return f'pip install "gacar[{extra}]" (from a clone: pip install ".[{extra}]")'


class GacarError(Exception):
    """Base class of gacar's own errors; the CLI prints them as one line."""


class GacarWarning(UserWarning):
    """Base class of gacar's warnings; the CLI prints them as one line."""


class RunFileError(GacarError):
    """A file that is not a gacar run file, of a newer version, or damaged."""


class RunExistsError(RunFileError):
    """A new run was to be written where a run file already is."""


class RunLockedError(RunFileError):
    """Another writer holds the run file's lock."""


class RunFileWarning(GacarWarning):
    """A run file was cut short; the complete generations before the cut were loaded."""


class NetworkFileError(GacarError):
    """A network file that is not ours, of a newer version, or inconsistent."""


class RoadFileError(GacarError):
    """A road file that cannot be read: one line naming the file and what is wrong."""


class NeatConfigError(GacarError, ValueError):
    """A NEAT config file that neat-python (or the cars) cannot use: one line naming the
    key."""


class InputRefused(GacarError):
    """A path given to read is not a regular file."""


class OutputRefused(GacarError):
    """A command was to write a path that it may not write over."""


class EvaluatorError(GacarError):
    """An evaluator that cannot drive a batch (a cluster that failed it for good)."""


class MissingLibrary(GacarError, ValueError):
    """A strategy whose library is not installed: one line naming the extra."""


class LibraryError(GacarError, ValueError):
    """An exception a strategy's library raised inside ask or tell, as one line."""


class ReplayMismatch(GacarError):
    """A re-simulation differs from the run file."""
