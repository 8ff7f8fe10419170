"""Training errors: misuse of fit / evaluate / export (bad arguments, unusable run or data directories)."""

from __future__ import annotations


class TrainingError(ValueError):
    """A run or its arguments cannot be used; the message says what was expected."""
