"""Domain exceptions. Every message says what was expected; the API maps them to 4xx in one place."""

from __future__ import annotations


class C2GError(Exception):
    """Base class of every error the c2g library raises on misuse."""


class UnknownRobotError(C2GError, KeyError):
    """A robot name that is not registered."""

    def __init__(self, name: str, valid_names: list[str] | tuple[str, ...]) -> None:
        self.name = name
        self.valid_names = tuple(valid_names)
        super().__init__(f"unknown robot {name!r}; expected one of: {', '.join(self.valid_names)}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return self.args[0]


class InvalidConfigurationError(C2GError, ValueError):
    """Joint configurations of the wrong shape, non-finite, or outside the joint limits."""


class InvalidPointCloudError(C2GError, ValueError):
    """An obstacle point cloud of the wrong shape, empty, or with NaN/inf values."""


class InvalidPrimitiveError(C2GError, ValueError):
    """An obstacle primitive (box, sphere, cylinder, circle) with invalid parameters."""


class InvalidWorkspaceError(C2GError, ValueError):
    """A workspace that does not fit the robot it is used with (for example 3-D obstacles for planar2)."""


class URDFError(C2GError, ValueError):
    """A URDF the robot model cannot be built from; the message names the offending element."""
