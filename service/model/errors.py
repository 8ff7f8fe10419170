"""Model errors: an exported model that cannot be loaded. Messages name the file and what was expected."""

from __future__ import annotations

from service.errors import C2GError


class ModelLoadError(C2GError, ValueError):
    """A model directory whose manifest, encoder or head is missing, corrupt or for another robot."""


class WeightsMismatchError(C2GError, ValueError):
    """Generated weights whose shapes do not fit the model they are evaluated with."""
