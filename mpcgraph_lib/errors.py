"""Exception types for bad input.

Every error a user can cause (a malformed map, an impossible vessel file, an
unreachable goal, a bad option) is raised as one of these, with a one-line
message that names the problem and the offending value.  The command line turns
them into ``mpcgraph <cmd>: error: ...`` on stderr and exit code 2.

Messages name the library's arguments, not command-line flags: an error about an argument
starts with its name (``out 'runs/x' is a file``) and points to another one as ``set NAME``
(``...; set force to overwrite``); the names are listed in :attr:`MpcGraphError.arguments`,
and the command line words them as its flags (``--out``, ``use --force``).
"""

from __future__ import annotations

__all__ = ["MpcGraphError", "MapError", "VesselError", "ConfigError", "PlanningError", "check_choice"]


class MpcGraphError(ValueError):
    """Base class of every bad-input error raised by :mod:`mpcgraph_lib`.

    Parameters
    ----------
    message : str
        One line naming the problem and the offending value.
    arguments : tuple of str, optional
        The library arguments the message names (see the module docstring).
    """

    def __init__(self, message: str = "", *, arguments: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.arguments = tuple(arguments)


class MapError(MpcGraphError):
    """A map file or map geometry is unusable (format, polygons, free space)."""


class VesselError(MpcGraphError):
    """A vessel file is unusable (missing parameter, wrong unit, bad matrix)."""


class ConfigError(MpcGraphError):
    """An option or setting is out of range (seed, probabilities, runs, SNR, paths)."""


class PlanningError(MpcGraphError):
    """The planning problem has no answer (start in an obstacle, goal unreachable)."""


def check_choice(name: str, value: object, choices: tuple[str, ...]) -> str:
    """A setting that must be one of a few words, checked.

    Parameters
    ----------
    name : str
        The library argument's name (named in the message and in ``arguments``).
    value : object
        The value given.
    choices : tuple of str
        The words it may be.

    Returns
    -------
    str
        ``value``.

    Raises
    ------
    ConfigError
        Any other value: ``"<name> must be one of <choices>, got <value>"``.
    """
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(f"{name} must be one of {', '.join(choices)}, got {value!r}", arguments=(name,))
    return value
