"""FMI variables declared as data: one ``Var`` per variable, and the names of vectors and matrices.

Vectors are ``x[1]``, ``x[2]``, ``x[3]`` (x, y, z) and matrices ``M[i,j]`` (row i, column j).
"""

from __future__ import annotations

from typing import Any, NamedTuple

__all__ = ["MATRIX", "XYZ", "Var", "matrix", "parameter", "vector"]

XYZ = (1, 2, 3)
MATRIX = tuple((i, j) for i in XYZ for j in XYZ)
_AXES = "xyz"


class Var(NamedTuple):
    """One FMI variable: name, type ('Real', 'Integer', 'Boolean', 'String'), causality, start, unit, description."""

    name: str
    kind: str
    causality: str
    start: Any
    unit: str | None
    description: str
    variability: str | None = None  # default: continuous for Real, discrete otherwise; fixed for parameters
    max_length: int | None = None  # String only: the most characters a value may have (default: the slave's)


def vector(prefix: str, causality: str, unit: str | None, what: str, start=0.0, axes=_AXES) -> list[Var]:
    """Real variables ``prefix[1..n]``, one per axis name in ``axes``; parameters start unset."""
    if causality == "parameter":
        start = None
    return [Var(f"{prefix}[{k}]", "Real", causality, start, unit, f"{what}, {axis}")
            for k, axis in enumerate(axes, 1)]


def matrix(prefix: str, causality: str, unit: str | None, what: str, identity_start: bool = False) -> list[Var]:
    """Real variables ``prefix[i,j]``, row-major; inputs and outputs start at 0 or at the identity."""
    return [Var(f"{prefix}[{i},{j}]", "Real", causality,
                None if causality == "parameter" else float(identity_start and i == j),
                unit, f"{what}, row {i}, column {j}") for i, j in MATRIX]


def parameter(name: str, kind: str, unit: str | None, description: str, variability: str | None = None,
              max_length: int | None = None) -> Var:
    """A parameter; its start value comes from the FMU's defaults file."""
    return Var(name, kind, "parameter", None, unit, description, variability, max_length)
