"""The robot registry: ``get_robot(name)``, the one way a stage learns about a robot."""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

from twistwalk.errors import ParameterError
from twistwalk.robots.declarations import BIPED7, RABBIT
from twistwalk.robots.description import RobotDeclaration, RobotDescription, describe

__all__ = ["DEFAULT_ROBOT", "UnknownRobotError", "get_robot", "robot_names", "urdf_path_of"]

#: The robot of every command when ``--robot`` is not given.
DEFAULT_ROBOT = "biped7"
_DECLARATIONS: dict[str, RobotDeclaration] = {d.name: d for d in (BIPED7, RABBIT)}


class UnknownRobotError(ParameterError):
    """A robot name that is not registered.

    Attributes
    ----------
    name : str
        The name asked for.
    known : tuple of str
        The registered names.
    """

    def __init__(self, name: str, known: tuple[str, ...], where: str = "") -> None:
        at = f"{where}: " if where else ""
        super().__init__(
            f"{at}unknown robot {name!r}; the registered robots are {', '.join(known)} "
            "(give one with --robot NAME)"
        )
        self.name = name
        self.known = known


def robot_names() -> tuple[str, ...]:
    """Return the registered robots' names, the default first."""
    return tuple(_DECLARATIONS)


def urdf_path_of(declaration: RobotDeclaration) -> Path:
    """Return the URDF of ``declaration``: the installed package data, else the source tree's."""
    packaged = Path(str(resources.files("twistwalk"))) / "data" / declaration.urdf_file
    if packaged.is_file():
        return packaged
    return Path(__file__).resolve().parents[2] / "urdf" / declaration.urdf_file


def get_robot(name: str = DEFAULT_ROBOT, *, where: str = "") -> RobotDescription:
    """Return the description of the registered robot ``name`` (read once, then cached).

    ``where`` names the caller in the error (e.g. ``"simulate"``).

    Raises
    ------
    UnknownRobotError
        If ``name`` is not registered (one line naming the registered robots).
    ModelError
        If the robot's URDF does not match its declaration.
    """
    if not isinstance(name, str) or name not in _DECLARATIONS:
        raise UnknownRobotError(str(name), robot_names(), where)
    return _described(name)


@cache
def _described(name: str) -> RobotDescription:
    declaration = _DECLARATIONS[name]
    return describe(declaration, urdf_path_of(declaration))
