"""Variable names the host side shares: vectors ``x[1..3]``, matrices ``M[i,j]``, and the system's wiring.

The two FMUs name both ends of each connection alike: the plant's state
outputs feed the controller's measurement inputs of the same name, the
controller's command feeds the plant's inputs of the same name.
"""

from __future__ import annotations

__all__ = ["COMMAND", "MATRIX", "STATE", "XYZ", "matrix", "vector"]

XYZ = (1, 2, 3)
MATRIX = tuple((i, j) for i in XYZ for j in XYZ)


def vector(name: str, n: int = 3) -> list[str]:
    """``name[1]`` ... ``name[n]``."""
    return [f"{name}[{k}]" for k in range(1, n + 1)]


def matrix(name: str) -> list[str]:
    """``name[1,1]``, ``name[1,2]``, ... ``name[3,3]``, row by row."""
    return [f"{name}[{i},{j}]" for i, j in MATRIX]


# plant -> controller: the measured state; controller -> plant: the command
STATE = tuple(vector("position") + vector("velocity") + matrix("R") + vector("omega"))
COMMAND = ("thrust", *vector("torque"))
