"""The FMI host layer: FMU instances over fmpy, raw-call ports for the hot loop, typed values."""

from .instance import STATUS_NAMES, FmuError, FmuInstance, LogMessage, RealPort
from .values import ValueTypeError, convert_value

__all__ = ["STATUS_NAMES", "FmuError", "FmuInstance", "LogMessage", "RealPort", "ValueTypeError", "convert_value"]
