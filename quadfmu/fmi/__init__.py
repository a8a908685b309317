"""The FMI host layer: FMU instances over fmpy, raw-call ports for the hot loop, typed values."""

from .instance import STATUS_NAMES, FmuError, FmuInstance, LogMessage, RealPort
from .values import convert_value

__all__ = ["STATUS_NAMES", "FmuError", "FmuInstance", "LogMessage", "RealPort", "convert_value"]
