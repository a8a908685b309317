"""The numbers a run is judged by, from its recorded columns (a structured array, a dict or a result CSV's columns).

One computation serves ``quadfmu simulate``'s summary, the sweep's table rows and the report.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..system.names import XYZ
from .spec import METRICS

__all__ = ["MetricsRecorder", "Summary", "outcome_row", "run_metrics", "summarize"]


class Summary(NamedTuple):
    duration: float  # s
    rms_position_error: float  # m
    final_position_error: float  # m
    max_position_error: float  # m
    max_thrust: float
    thrust_bound: float  # 0 when unknown (external reference)
    lyapunov_monotone: bool  # V never increased beyond round-off
    lyapunov_ratio: float  # V(end) / V(start)

    def lines(self) -> list[str]:
        bound = f"{self.thrust_bound:.4g}" if self.thrust_bound > 0 else "unknown (external reference)"
        within = "" if self.thrust_bound <= 0 else ("  (within)" if self.max_thrust <= self.thrust_bound
                                                     else "  (EXCEEDED)")
        return [
            f"simulated {self.duration:g} s",
            f"position error: RMS {self.rms_position_error:.3e} m, final {self.final_position_error:.3e} m, "
            f"max {self.max_position_error:.3e} m",
            f"thrust: max {self.max_thrust:.4g}, design bound {bound}{within}",
            f"Lyapunov function V: {'non-increasing' if self.lyapunov_monotone else 'INCREASED at some step'}, "
            f"V(end)/V(start) = {self.lyapunov_ratio:.3e}",
        ]


class MetricsRecorder:
    """The metrics of a run computed row by row as the master records them: memory stays flat however long it runs.

    Also a recorder for :class:`quadfmu.engine.Master` (``start``, ``append``, ``finish``);
    :func:`summarize` and :func:`run_metrics` feed recorded columns through the same code.
    """

    def __init__(self, prefix: str = "controller.", settle_tolerance: float = 0.05):
        self.prefix = prefix
        self.settle_tolerance = settle_tolerance

    def start(self, columns):
        p = self.prefix
        index = {name: k for k, name in enumerate(columns)}
        try:
            self._error = [index[f"{p}position_error[{k}]"] for k in XYZ]
            self._V, self._thrust, self._bound = index[f"{p}lyapunov"], index[f"{p}thrust"], index[f"{p}thrust_bound"]
            self._torque = [index[f"{p}torque[{k}]"] for k in XYZ]
        except KeyError as error:
            raise KeyError(f"the recording lacks the column {error.args[0]}") from None
        self.rows = 0
        self._t0 = self._t = math.nan
        self._square_sum = self._max_error = self._final_error = 0.0
        self._max_thrust = self._max_torque = -math.inf
        self._bound_value = 0.0
        self._V0 = self._V_last = math.nan
        self._max_rise = -math.inf
        self._max_abs_V = 0.0
        self._last_outside = None  # index of the last row outside the settling tolerance
        self._after_outside = None  # time of the row after it

    def append(self, row):
        t = row[0]
        e = math.sqrt(sum(row[k] * row[k] for k in self._error))
        V = row[self._V]
        if self.rows == 0:
            self._t0, self._V0 = t, V
        else:
            self._max_rise = max(self._max_rise, V - self._V_last)
        if self._last_outside is not None and self._last_outside == self.rows - 1:
            self._after_outside = t
        if e > self.settle_tolerance:
            self._last_outside = self.rows
        self.rows += 1
        self._t, self._V_last = t, V
        self._square_sum += e * e
        self._max_error = max(self._max_error, e)
        self._final_error = e
        self._max_thrust = max(self._max_thrust, row[self._thrust])
        self._max_torque = max(self._max_torque, *(abs(row[k]) for k in self._torque))
        self._bound_value = row[self._bound]
        self._max_abs_V = max(self._max_abs_V, abs(V))

    def finish(self, complete):
        pass

    def summary(self) -> Summary:
        # Round-off in V is relative to its scale: allow 1e-9 of its largest value.
        monotone = self.rows < 2 or self._max_rise <= 1e-9 * max(self._max_abs_V, 1e-300)
        return Summary(float(self._t - self._t0), math.sqrt(self._square_sum / max(self.rows, 1)), self._final_error,
                       self._max_error, self._max_thrust, self._bound_value, bool(monotone),
                       self._V_last / self._V0 if self._V0 > 0 else 0.0)

    def settling_time(self) -> float:
        """Time from the start after which the error stays within the tolerance; NaN if it ends outside."""
        if self._last_outside is None:
            return 0.0
        if self._last_outside == self.rows - 1:
            return math.nan
        return float(self._after_outside - self._t0)

    def metrics(self) -> dict:
        s = self.summary()
        return {"rms_position_error": s.rms_position_error, "max_position_error": s.max_position_error,
                "final_position_error": s.final_position_error, "settling_time": self.settling_time(),
                "max_thrust": s.max_thrust, "thrust_bound": s.thrust_bound, "max_torque": self._max_torque,
                "lyapunov_monotone": s.lyapunov_monotone, "lyapunov_ratio": s.lyapunov_ratio,
                "simulated_time": s.duration}


def _fed(result, prefix: str, settle_tolerance: float = 0.05) -> MetricsRecorder:
    """A MetricsRecorder fed the rows of recorded columns (``result[name]`` gives a column)."""
    p = prefix
    names = (["time"] + [f"{p}position_error[{k}]" for k in XYZ] + [f"{p}lyapunov", f"{p}thrust", f"{p}thrust_bound"]
             + [f"{p}torque[{k}]" for k in XYZ])
    columns = [np.asarray(result[n], dtype=float) if n in _names(result) else None for n in names]
    if columns[-1] is None:  # a recording without the torques (a summary needs none)
        columns[-3:] = [np.zeros_like(columns[0])] * 3
    recorder = MetricsRecorder(prefix, settle_tolerance)
    recorder.start(names)
    for row in zip(*(c.tolist() for c in columns)):
        recorder.append(row)
    return recorder


def _names(result):
    return result.dtype.names if hasattr(result, "dtype") else result.keys()


def summarize(result, prefix: str = "controller.") -> Summary:
    """``result[name]`` gives a column; ``prefix`` is the controller's component name plus a dot."""
    return _fed(result, prefix).summary()


def run_metrics(result, settle_tolerance: float = 0.05, prefix: str = "controller.") -> dict:
    """The metrics of a run from its recorded columns (a structured array, a dict or a result CSV's columns)."""
    return _fed(result, prefix, settle_tolerance).metrics()


def outcome_row(columns: dict, reason: str | None, settings: dict) -> dict:
    """success, reason and the metrics of a run's columns (NaN where there are too few rows)."""
    criteria = settings["criteria"]
    metrics = {name: math.nan for name in METRICS[2:-1]}
    metrics["lyapunov_monotone"] = False
    if columns and len(columns["time"]) >= 2:
        metrics.update(run_metrics(columns, criteria["settle_tolerance"]))
    final_limit = criteria.get("final_position_error")
    if reason is None and final_limit is not None and not metrics["final_position_error"] <= final_limit:
        reason = f"not converged: final position error {metrics['final_position_error']:.4g} m > {final_limit:g} m"
    return {"success": reason is None, "reason": reason or "", **metrics}
