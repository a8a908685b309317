"""The numbers a run is judged by, from its recorded columns (a structured array, a dict or a result CSV's columns).

One computation serves ``quadfmu simulate``'s summary, the sweep's table rows and the report.
"""

from __future__ import annotations

from typing import NamedTuple

import math

import numpy as np

from ..system.names import XYZ
from .spec import METRICS

__all__ = ["Summary", "outcome_row", "run_metrics", "settling_time", "summarize"]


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


def summarize(result, prefix: str = "controller.") -> Summary:
    """``result[name]`` gives a column; ``prefix`` is the controller's component name plus a dot."""
    t = np.asarray(result["time"], dtype=float)
    error = np.sqrt(sum(np.asarray(result[f"{prefix}position_error[{k}]"], dtype=float) ** 2 for k in XYZ))
    V = np.asarray(result[f"{prefix}lyapunov"], dtype=float)
    thrust = np.asarray(result[f"{prefix}thrust"], dtype=float)
    bound = float(np.asarray(result[f"{prefix}thrust_bound"], dtype=float)[-1])
    # Round-off in V is relative to its scale: allow 1e-9 of its largest value.
    monotone = bool(np.all(np.diff(V) <= 1e-9 * max(np.max(np.abs(V)), 1e-300)))
    return Summary(
        float(t[-1] - t[0]), float(np.sqrt(np.mean(error ** 2))), float(error[-1]), float(np.max(error)),
        float(np.max(thrust)), bound, monotone, float(V[-1] / V[0]) if V[0] > 0 else 0.0)


def settling_time(t, error, tolerance: float) -> float:
    """Time from the start after which the error stays within ``tolerance``; NaN if it ends outside."""
    t = np.asarray(t, dtype=float)
    outside = np.flatnonzero(np.asarray(error, dtype=float) > tolerance)
    if outside.size == 0:
        return 0.0
    if outside[-1] == len(t) - 1:
        return math.nan
    return float(t[outside[-1] + 1] - t[0])


def run_metrics(result, settle_tolerance: float = 0.05, prefix: str = "controller.") -> dict:
    """The metrics of a run from its recorded columns (a structured array, a dict or a result CSV's columns)."""
    s = summarize(result, prefix)
    t = np.asarray(result["time"], dtype=float)
    error = np.sqrt(sum(np.asarray(result[f"{prefix}position_error[{k}]"], dtype=float) ** 2 for k in XYZ))
    torque = max(float(np.max(np.abs(np.asarray(result[f"{prefix}torque[{k}]"], dtype=float)))) for k in XYZ)
    return {"rms_position_error": s.rms_position_error, "max_position_error": s.max_position_error,
            "final_position_error": s.final_position_error,
            "settling_time": settling_time(t, error, settle_tolerance), "max_thrust": s.max_thrust,
            "thrust_bound": s.thrust_bound, "max_torque": torque, "lyapunov_monotone": s.lyapunov_monotone,
            "lyapunov_ratio": s.lyapunov_ratio, "simulated_time": s.duration}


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
