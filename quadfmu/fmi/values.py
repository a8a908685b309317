"""Values for FMI variables: what a user or a file gives, converted to the variable's declared type."""

from __future__ import annotations

__all__ = ["convert_value"]


def convert_value(name: str, kind: str, value):
    """``value`` (a number, bool or string, e.g. from a command line) as the variable's declared type."""
    text = value.strip() if isinstance(value, str) else None
    try:
        if kind == "Real":
            if isinstance(value, bool):
                raise ValueError
            return float(text if text is not None else value)
        if kind in ("Integer", "Enumeration"):
            if isinstance(value, bool):
                raise ValueError
            if text is not None:
                return int(text)
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            return int(value)
        if kind == "Boolean":
            if text is not None:
                if text.lower() not in ("true", "false", "1", "0"):
                    raise ValueError
                return text.lower() in ("true", "1")
            if isinstance(value, bool) or value in (0, 1):
                return bool(value)
            raise ValueError
        if kind == "String":
            if not isinstance(value, str):
                raise ValueError
            return value
    except (TypeError, ValueError):
        raise TypeError(f"{name} is a {kind} variable: {value!r} is not a valid {kind}") from None
    raise TypeError(f"{name} has unsupported type {kind}")
