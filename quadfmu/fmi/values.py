"""Values for FMI variables: what a user or a file gives, converted strictly to the variable's declared type.

Text is parsed strictly (``1_0``, ``0x10``, ``inf``, ``1e400`` and
surrounding junk are refused), numbers are range-checked for their FMI type
(a Real must be finite, an Integer must fit 32 bits), and nothing is wrapped
or rounded silently.
"""

from __future__ import annotations

import math
import re

from ..errors import QuadfmuError

__all__ = ["INTEGER_RANGE", "ValueTypeError", "convert_value"]

INTEGER_RANGE = (-2**31, 2**31 - 1)  # fmi2Integer is a C int
_REAL = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")


class ValueTypeError(QuadfmuError, TypeError):
    """A value that is not one of the variable's declared type (or not in its range)."""


def _bad(name: str, kind: str, value, why: str = "") -> ValueTypeError:
    shown = repr(value) if len(repr(value)) <= 80 else repr(value)[:77] + "..."
    return ValueTypeError(f"{name} is a {kind} variable: {shown} is not a valid {kind}{why}")


def convert_value(name: str, kind: str, value):
    """``value`` (a number, bool or string, e.g. from a command line) as the variable's declared type."""
    text = value.strip() if isinstance(value, str) else None
    if kind == "Real":
        if text is not None:
            if not _REAL.fullmatch(text):
                raise _bad(name, kind, value)
            number = float(text)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            number = float(value)
        else:
            raise _bad(name, kind, value)
        if not math.isfinite(number):
            raise _bad(name, kind, value, " (it must be finite)")
        return number
    if kind in ("Integer", "Enumeration"):
        if text is not None:
            if not _INTEGER.fullmatch(text):
                raise _bad(name, kind, value)
            number = int(text)
        elif isinstance(value, int) and not isinstance(value, bool):
            number = value
        elif isinstance(value, float) and value.is_integer():
            number = int(value)
        else:
            raise _bad(name, kind, value)
        if not INTEGER_RANGE[0] <= number <= INTEGER_RANGE[1]:
            raise _bad(name, kind, value, f" (it must fit 32 bits: {INTEGER_RANGE[0]} to {INTEGER_RANGE[1]})")
        return number
    if kind == "Boolean":
        if text is not None:
            if text.lower() not in ("true", "false", "1", "0"):
                raise _bad(name, kind, value, " (true, false, 1 or 0)")
            return text.lower() in ("true", "1")
        if isinstance(value, bool) or (isinstance(value, int) and value in (0, 1)):
            return bool(value)
        raise _bad(name, kind, value)
    if kind == "String":
        if not isinstance(value, str):
            raise _bad(name, kind, value)
        return value
    raise ValueTypeError(f"{name} has unsupported type {kind}")
