"""Errors that name what is wrong, where, and why."""

from __future__ import annotations


class DesignError(ValueError):
    """A design description is invalid.

    ``field`` is the path of the offending value (``"joints.soft.section.width"``),
    ``reason`` says what is wrong with it.
    """

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}" if field else reason)

    def within(self, prefix: str) -> "DesignError":
        """The same error with ``prefix`` put in front of its field path."""
        path = f"{prefix}.{self.field}" if self.field and not self.field.startswith("[") else f"{prefix}{self.field}"
        return DesignError(path, self.reason)


class ConvergenceError(RuntimeError):
    """A solver did not converge; the message says where it stopped and why."""

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result
