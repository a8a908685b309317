"""The base of every error the host side raises on bad input or a failed run.

Each layer raises its own subclass (``FmuError``, ``SystemDataError``,
``SimulationError``, ``BuildError``, ``SpecError``, ``UsageError``); the
command line catches this one class and prints its one-line message.
"""

from __future__ import annotations

__all__ = ["QuadfmuError"]


class QuadfmuError(Exception):
    """Bad input or a failed run, with a one-line message that names what and why."""

    def __str__(self) -> str:
        return " ".join(super().__str__().split())
