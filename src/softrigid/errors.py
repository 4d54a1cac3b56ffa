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


class UnstableEquilibriumError(RuntimeError):
    """A quantity that exists only at a stable equilibrium was asked of an unstable one.

    ``quantity`` names what was asked (``"tension-held compliance"``), ``min_eigenvalue``
    is the smallest eigenvalue of the tangent stiffness (negative: unstable).
    """

    def __init__(self, quantity: str, min_eigenvalue: float, where: str = ""):
        self.quantity = quantity
        self.min_eigenvalue = float(min_eigenvalue)
        self.where = where
        super().__init__(f"{where + ': ' if where else ''}the equilibrium is unstable (smallest tangent stiffness "
                         f"eigenvalue {self.min_eigenvalue:.3g}): it has no {quantity}; use a stable equilibrium, "
                         "or the joint-stiffness-only model (stiffness \"paper\")")


class MissingDependencyError(ImportError):
    """An optional package a function needs is not installed.

    ``package`` is the missing package, ``install_hint`` the command that installs it
    (``"pip install manifold3d"``).
    """

    def __init__(self, package: str, install_hint: str, needed_for: str = ""):
        self.package = package
        self.install_hint = install_hint
        self.needed_for = needed_for
        super().__init__(f"{needed_for + ' needs' if needed_for else 'needs'} the package {package!r}, which is not "
                         f"installed: {install_hint}", name=package)


class OutputError(OSError):
    """An output file or folder cannot be written: ``path`` and the ``reason``."""

    def __init__(self, path, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"cannot write {self.path}: {reason}")

    def __str__(self) -> str:  # OSError's own formatting would show the args tuple
        return self.args[0]
