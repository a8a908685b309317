"""The numbers a run is judged by, computed row by row as the master records them (memory stays flat).

One computation serves ``quadfmu simulate``'s summary (and ``--json``), the
sweep's table rows, the report and the plots:

* position error: RMS, max and final over the run; the settling time to a
  tolerance (the time after which the error stays within it) and the
  steady-state RMS and max after it, where the question is tracking rather
  than the initial transient. The error is the controller's position_error,
  except with measurement noise or delay, where it is the true position's
  (plant.true_position - controller.position_reference): the vehicle's
  tracking, not the sensor's;
* the estimates at the end, beside what the plant says they should be, and
  the time an estimate sat at a bound of its set;
* yaw error: final, and largest after settling;
* thrust: min and max against the design bound; a negative thrust means the
  law needs thrust reversal, which real rotors cannot give;
* torque: the largest |torque[k]|;
* the certificate's verdict (:mod:`.certificate`): V at every step when the
  master monitors it, else at the recorded rows;
* time with an actuator at a limit (the plant's ``actuators_at_limit``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..system.names import XYZ
from ..errors import QuadfmuError
from .certificate import V_FLOOR, CertificateMonitor, Verdict, certified_model, switched_on

__all__ = ["METRIC_NAMES", "SETTLE_TOLERANCE", "MetricsError", "MetricsRecorder", "Summary", "run_metrics",
           "summarize"]

SETTLE_TOLERANCE = 0.05  # m
FALL_DEPTH = 1.0  # m below both the start and the reference's lowest point: a fall
DIVERGENCE_FACTOR, DIVERGENCE_MARGIN = 2.0, 1.0  # an error that ends above 2 x its start + 1 m: diverged
# The units of the summary's numbers (its JSON form says them, as the text does).
UNITS = {"duration": "s", "settle_tolerance": "m", "settling_time": "s", "rms_position_error": "m",
         "max_position_error": "m", "final_position_error": "m", "steady_rms_position_error": "m",
         "steady_max_position_error": "m", "final_yaw_error": "rad", "steady_max_yaw_error": "rad",
         "min_thrust": "N", "max_thrust": "N", "thrust_bound": "N", "max_torque": "N.m", "time_at_limits": "s",
         "thrust_limit": "N", "start_altitude": "m", "lowest_altitude": "m", "final_altitude": "m",
         "reference_lowest_altitude": "m", "initial_position_error": "m"}
# The numbers of :meth:`MetricsRecorder.metrics`, in the order of a sweep table's columns.
METRIC_NAMES = ("rms_position_error", "max_position_error", "final_position_error", "settling_time",
                "steady_rms_position_error", "steady_max_position_error", "final_yaw_error", "min_thrust", "max_thrust",
                "thrust_bound", "max_torque", "time_at_limits", "certificate", "lyapunov_rises",
                "lyapunov_largest_rise", "lyapunov_ratio", "simulated_time")


class MetricsError(QuadfmuError):
    """A recording that lacks a column the metrics need."""


@dataclass(frozen=True)
class Estimate:
    """An estimate the controller outputs and keeps in a set (a projection), watched for time at a bound.

    A scalar in [low, high], or, with ``components``, a vector in the ball |x| <= high whose norm is
    watched. A bound without a parameter (``low_name`` None: the 0 of a drag or of a force's norm) is
    where the estimate rests when there is nothing to estimate, and is not reported.
    """

    column: str  # e.g. controller.thrust_ratio_estimate; for a vector, its name without [k]
    what: str  # for the summary: "the thrust estimate"
    low: float
    high: float
    low_name: str | None  # the parameters of the bounds, as --set names them
    high_name: str
    truth: float | tuple | None = None  # the value the plant says the estimate should reach, when it is known
    unit: str = ""
    components: tuple = ()  # the columns of a vector estimate

    def columns(self) -> tuple:
        return self.components or (self.column,)


@dataclass(frozen=True)
class FinalEstimate:
    """An estimate's value at the end of the run, beside what the plant says it should be."""

    name: str  # the output, e.g. drag_estimate
    value: float | tuple
    truth: float | tuple | None
    unit: str

    def text(self) -> str:
        def show(x):
            return f"({', '.join(f'{v:.4g}' for v in x)})" if isinstance(x, tuple) else f"{x:.4g}"

        unit = f" {self.unit}" if self.unit else ""
        truth = f" (the plant's: {show(self.truth)})" if self.truth is not None else ""
        return f"{self.name} {show(self.value)}{unit}{truth}"


@dataclass(frozen=True)
class PinnedEstimate:
    """An estimate that spent time at a bound of its interval."""

    parameter: str  # the bound's parameter
    bound: float
    time: float  # s at the bound
    fraction: float  # of the run
    truth: float | tuple | None
    suggestion: float | None  # a value of the parameter that would hold the truth, with a margin
    what: str = "the estimate"

    def line(self, what: str) -> str:
        head = (f"{what} sat at {self.parameter} = {self.bound:.4g} for {self.time:.3g} s "
                f"({100 * self.fraction:.3g} % of the run): the law needed more room")
        if self.suggestion is None:
            return f"{head}; widen {self.parameter}"
        return (f"{head}: the plant's value is {self.truth:.4g}; set {self.parameter}={self.suggestion:.3g} "
                "(check the thrust bound it gives with quadfmu check)")


@dataclass(frozen=True)
class RunContext:
    """What a summary needs to know of the run beyond its recording: the actuators' thrust limit, the estimates."""

    thrust_limit: float = math.nan  # the most thrust the plant's actuators give, in the thrust input's units
    thrust_limit_source: str = ""  # "the rotors" or "plant.thrust_max"
    estimates: tuple = ()
    # the measurement is noisy or late: the errors are the true position's (plant.true_position minus
    # controller.position_reference, at the same row), not what the controller was told
    true_error: bool = False


PIN_MARGIN = 1.05  # a suggested bound leaves the truth this much room
_PIN_RELATIVE = 1e-9  # an estimate this close to a bound is at it


def run_context(values, controller: str = "controller.", plant: str = "plant.", model=None) -> RunContext:
    """The context of a run from every parameter of it, qualified (``Master.parameter_values``); ``model``: its
    :func:`.certificate.certified_model`, if the caller has it already."""
    def get(name, default=None):
        return values.get(name, default)

    limit, source = math.nan, ""
    if str(get(f"{plant}actuator_model", "ideal")) == "rotors":
        try:
            limit = (4.0 * float(get(f"{plant}rotor_thrust_coefficient")) * float(get(f"{plant}rotor_speed_max")) ** 2
                     / float(get(f"{plant}k_T")))
            source = "the rotors"
        except (TypeError, ValueError, ZeroDivisionError):
            pass
    elif switched_on(get(f"{plant}thrust_limits")) and get(f"{plant}thrust_max") is not None:
        limit, source = float(get(f"{plant}thrust_max")), f"{plant}thrust_max"
    model = model if model is not None else certified_model(values, controller=controller, plant=plant)
    truths = model.truths
    estimates = []
    c = controller
    if switched_on(get(f"{c}adaptive_thrust")):
        estimates.append(Estimate(f"{c}thrust_ratio_estimate", "the thrust estimate",
                                  float(get(f"{c}thrust_ratio_min", 0.0)), float(get(f"{c}thrust_ratio_max", math.inf)),
                                  f"{c}thrust_ratio_min", f"{c}thrust_ratio_max", truths.get("thrust_ratio_estimate")))
    if switched_on(get(f"{c}adaptive_drag")):
        estimates.append(Estimate(f"{c}drag_estimate", "the drag estimate", 0.0,
                                  float(get(f"{c}drag_estimate_max", math.inf)), None, f"{c}drag_estimate_max",
                                  truths.get("drag_estimate"), "N s/m"))
    if switched_on(get(f"{c}adaptive_force")):
        estimates.append(Estimate(f"{c}force_estimate", "the force estimate", 0.0,
                                  float(get(f"{c}force_estimate_max", math.inf)), None, f"{c}force_estimate_max",
                                  truths.get("force_estimate"), "N",
                                  tuple(f"{c}force_estimate[{k}]" for k in XYZ)))
    return RunContext(limit, source, tuple(estimates), model.measurement_differs)


@dataclass
class Summary:
    duration: float  # s
    settle_tolerance: float  # m
    settling_time: float  # s from the start; NaN: never settled
    rms_position_error: float  # m, over the run
    max_position_error: float
    final_position_error: float
    steady_rms_position_error: float  # m, after settling (NaN: never settled)
    steady_max_position_error: float
    final_yaw_error: float  # rad, |.|
    steady_max_yaw_error: float  # rad, after settling
    min_thrust: float
    max_thrust: float
    thrust_bound: float  # 0 when unknown (external reference)
    max_torque: float  # largest |torque[k]|
    time_at_limits: float  # s with an actuator at a limit (NaN: not recorded)
    verdict: Verdict
    thrust_limit: float = math.nan  # the most the actuators give (NaN: no limit known)
    thrust_limit_source: str = ""
    pinned: tuple = ()  # PinnedEstimate of each estimate that spent time at a bound
    start_altitude: float = math.nan  # m, the vehicle's z at the start, its lowest, at the end
    lowest_altitude: float = math.nan
    final_altitude: float = math.nan
    reference_lowest_altitude: float = math.nan  # m, the reference's lowest z over the run
    initial_position_error: float = math.nan  # m
    on_ground: bool = False  # the plant's ground plane holds the vehicle at the end
    estimates: tuple = ()  # FinalEstimate of each estimator that is on
    true_error: bool = False  # the errors are of the true position (a noisy or late measurement)

    @property
    def fell(self) -> bool:
        """The vehicle ended on the ground, or more than FALL_DEPTH below its start and the reference."""
        return self.on_ground or (self.final_altitude < min(self.start_altitude, self.reference_lowest_altitude)
                                  - FALL_DEPTH)

    @property
    def diverged(self) -> bool:
        """The position error ended far beyond where it started: the law lost the vehicle."""
        return self.final_position_error > DIVERGENCE_FACTOR * self.initial_position_error + DIVERGENCE_MARGIN

    @property
    def needs_reversible_thrust(self) -> bool:
        return self.min_thrust < 0.0

    def lines(self) -> list[str]:
        bound = f"{self.thrust_bound:.4g} N" if self.thrust_bound > 0 else "unknown (external reference)"
        within = "" if self.thrust_bound <= 0 else ("  (within)" if self.max_thrust <= self.thrust_bound
                                                     else "  (EXCEEDED)")
        reversal = ("  NEEDS REVERSIBLE THRUST: the law commanded a negative thrust, which rotors cannot give"
                    if self.needs_reversible_thrust else "")
        settled = (f"settles within {self.settle_tolerance:g} m at t = {self.settling_time:.3g} s; after it: RMS "
                   f"{self.steady_rms_position_error:.3e} m, max {self.steady_max_position_error:.3e} m"
                   if math.isfinite(self.settling_time) else
                   f"does not settle within {self.settle_tolerance:g} m")
        lines = [
            f"simulated {self.duration:g} s",
            f"position error{' (true position; the measurement is noisy or late)' if self.true_error else ''}: "
            f"RMS {self.rms_position_error:.3e} m, final {self.final_position_error:.3e} m, "
            f"max {self.max_position_error:.3e} m; {settled}",
        ]
        if math.isfinite(self.final_yaw_error):
            steady = (f", largest after settling {math.degrees(self.steady_max_yaw_error):.3g} deg"
                      if math.isfinite(self.steady_max_yaw_error) else "")
            lines.append(f"yaw error: final {math.degrees(self.final_yaw_error):.3g} deg{steady} (rad in --json)")
        actuators = ""
        if math.isfinite(self.thrust_limit):
            over = self.max_thrust > self.thrust_limit
            actuators = (f"; {self.thrust_limit_source} give at most {self.thrust_limit:.4g} N"
                         + (" (EXCEEDED: the command was more than the actuators give)" if over else ""))
        lines.append(f"thrust: min {self.min_thrust:.4g} N, max {self.max_thrust:.4g} N, design bound {bound}"
                     f"{within}{actuators}{reversal}")
        limits = (f"; an actuator at a limit for {self.time_at_limits:.3g} s ({100 * self.time_at_limits / self.duration:.3g} %)"
                  if math.isfinite(self.time_at_limits) and self.duration > 0 else "")
        lines.append(f"torque: max |torque[k]| {self.max_torque:.4g} N.m{limits}")
        if self.estimates:
            lines.append(f"estimates at the end: {'; '.join(e.text() for e in self.estimates)}")
        for pinned in self.pinned:
            lines.append(f"adaptation: {pinned.line(pinned.what)}")
        if self.fell:
            where = "on the ground" if self.on_ground else f"{self.start_altitude - self.final_altitude:.3g} m below its start"
            lines.append(f"FELL: the vehicle ended {where} (lowest altitude {self.lowest_altitude:.3g} m; the "
                         f"reference's lowest {self.reference_lowest_altitude:.3g} m)")
        elif self.diverged:
            lines.append(f"DIVERGED: the position error grew from {self.initial_position_error:.3g} m to "
                         f"{self.final_position_error:.3g} m")
        return lines + self.verdict.lines()

    def as_dict(self) -> dict:
        out = asdict(self)
        verdict = self.verdict
        out["verdict"] = {"label": verdict.label, "holds": verdict.holds, "inside_certified_model": verdict.inside,
                          "departures": list(verdict.departures), "steps": verdict.steps, "rises": verdict.rises,
                          "largest_rise": verdict.largest_rise, "largest_rise_time": verdict.largest_rise_time,
                          "V0": verdict.V0, "V_end": verdict.V_end, "floor": V_FLOOR,
                          "rises_below_floor": verdict.floor_rises, "largest_V_below_floor": verdict.floor_V,
                          "rises_within_tolerance": verdict.small_rises, "V_min": verdict.V_min,
                          "V_min_time": verdict.V_min_time, "V_grew_from_minimum": verdict.grew_from_minimum}
        out["needs_reversible_thrust"] = self.needs_reversible_thrust
        out["fell"], out["diverged"] = self.fell, self.diverged
        out["pinned"] = [asdict(p) for p in self.pinned]
        out["verdict"]["estimated"] = list(verdict.estimated)
        out["estimates"] = {e.name: {"value": list(e.value) if isinstance(e.value, tuple) else e.value,
                                     "truth": list(e.truth) if isinstance(e.truth, tuple) else e.truth,
                                     "unit": e.unit} for e in self.estimates}
        out["units"] = dict(UNITS)
        return out

    def metrics(self) -> dict:
        """The numbers of :data:`METRIC_NAMES` (a sweep table's metric columns)."""
        v = self.verdict
        return {"rms_position_error": self.rms_position_error, "max_position_error": self.max_position_error,
                "final_position_error": self.final_position_error, "settling_time": self.settling_time,
                "steady_rms_position_error": self.steady_rms_position_error,
                "steady_max_position_error": self.steady_max_position_error, "final_yaw_error": self.final_yaw_error,
                "min_thrust": self.min_thrust, "max_thrust": self.max_thrust, "thrust_bound": self.thrust_bound,
                "max_torque": self.max_torque, "time_at_limits": self.time_at_limits, "certificate": v.label,
                "lyapunov_rises": v.rises, "lyapunov_largest_rise": v.largest_rise,
                "lyapunov_ratio": v.V_end / v.V0 if v.V0 > 0 else math.nan, "simulated_time": self.duration}


class MetricsRecorder:
    """The metrics of a run, row by row: a recorder for :class:`quadfmu.engine.Master` (start, append, finish).

    ``certificate``: the step monitor that checked V at every step of the same run; without
    it, V is checked at the recorded rows. ``departures`` says how the run leaves the certified
    model (see :func:`.certificate.model_departures`).
    """

    def __init__(self, prefix: str = "controller.", settle_tolerance: float = SETTLE_TOLERANCE,
                 certificate: CertificateMonitor | None = None, departures=(), plant: str = "plant.",
                 context: RunContext = RunContext()):
        self.prefix, self.plant = prefix, plant
        self.settle_tolerance = settle_tolerance
        self.certificate = certificate
        self.context = context
        self._rows_certificate = CertificateMonitor(
            f"{prefix}lyapunov", certificate.departures if certificate is not None else departures,
            estimated=certificate.estimated if certificate is not None else ())

    def needed(self) -> list[str]:
        """The columns a recording must have for the metrics (the others are used where present)."""
        p = self.prefix
        return ([f"{p}position_error[{k}]" for k in XYZ] + [f"{p}thrust", f"{p}thrust_bound"]
                + [f"{p}torque[{k}]" for k in XYZ] + [f"{p}lyapunov"])

    def start(self, columns):
        p = self.prefix
        index = {name: k for k, name in enumerate(columns)}
        self._true = None
        true_columns = [f"{self.plant}true_position[{k}]" for k in XYZ] + [f"{p}position_reference[{k}]" for k in XYZ]
        if self.context.true_error and all(name in index for name in true_columns):
            self._true = [index[name] for name in true_columns]
        try:
            self._error = [index[f"{p}position_error[{k}]"] for k in XYZ]
            self._thrust, self._bound = index[f"{p}thrust"], index[f"{p}thrust_bound"]
            self._torque = [index[f"{p}torque[{k}]"] for k in XYZ]
            index[f"{p}lyapunov"]
        except KeyError as error:
            raise MetricsError(f"the recording lacks the column {error.args[0]}") from None
        self._yaw = index.get(f"{p}yaw_error")
        self._limits = index.get(f"{self.plant}actuators_at_limit")
        q = self.plant
        self._z = index.get(f"{q}true_position[3]", index.get(f"{q}position[3]"))
        self._z_reference = index.get(f"{p}position_reference[3]")
        self._ground = index.get(f"{q}on_ground")
        self._estimates = [(e, [index[name] for name in e.columns()]) for e in self.context.estimates
                           if all(name in index for name in e.columns())]
        self._pinned_time = [[0.0, 0.0] for _ in self._estimates]  # s at the low and at the high bound
        self._estimate_values = [None] * len(self._estimates)
        self._z_start = self._z_low = self._z_end = self._z_ref_low = math.nan
        self._initial_error, self._on_ground = math.nan, False
        self._rows_certificate.start(columns)
        self.rows = 0
        self._t0 = self._t = math.nan
        self._square_sum = self._max_error = self._final_error = 0.0
        self._min_thrust, self._max_thrust, self._max_torque = math.inf, -math.inf, 0.0
        self._bound_value = 0.0
        self._final_yaw = math.nan
        self._limit_time, self._previous_t = 0.0, None
        self._reset_steady()
        self._ever_outside = False

    def _reset_steady(self):
        self._steady_t = None  # time of the first row of the current stretch within the tolerance
        self._steady_rows, self._steady_square_sum, self._steady_max, self._steady_max_yaw = 0, 0.0, 0.0, 0.0

    def append(self, row):
        t = row[0]
        if self._true is None:
            e = math.sqrt(sum(row[k] * row[k] for k in self._error))
        else:
            true = self._true
            e = math.sqrt(sum((row[true[k]] - row[true[k + 3]]) ** 2 for k in range(3)))
        if self.rows == 0:
            self._t0, self._initial_error = t, e
            if self._z is not None:
                self._z_start = self._z_low = row[self._z]
        if self._z is not None:
            self._z_end = row[self._z]
            self._z_low = min(self._z_low, self._z_end)
        if self._z_reference is not None:
            self._z_ref_low = min(self._z_ref_low, row[self._z_reference]) if self.rows else row[self._z_reference]
        if self._ground is not None:
            self._on_ground = row[self._ground] > 0.5
        if self._estimates:
            span = t - self._t if self.rows else 0.0
            for j, ((estimate, ks), times) in enumerate(zip(self._estimates, self._pinned_time)):
                if estimate.components:
                    vector = tuple(row[k] for k in ks)
                    self._estimate_values[j] = vector
                    x = math.sqrt(sum(v * v for v in vector))
                else:
                    x = self._estimate_values[j] = row[ks[0]]
                if not span:
                    continue
                if x <= estimate.low * (1 + _PIN_RELATIVE) and estimate.low_name is not None:
                    times[0] += span
                elif x >= estimate.high * (1 - _PIN_RELATIVE):
                    times[1] += span
        if e > self.settle_tolerance or not math.isfinite(e):
            self._ever_outside = True
            self._reset_steady()
        else:
            if self._steady_t is None:
                self._steady_t = t
            self._steady_rows += 1
            self._steady_square_sum += e * e
            self._steady_max = max(self._steady_max, e)
            if self._yaw is not None:
                self._steady_max_yaw = max(self._steady_max_yaw, abs(row[self._yaw]))
        self.rows += 1
        self._t = t
        self._square_sum += e * e
        self._max_error = max(self._max_error, e)
        self._final_error = e
        thrust = row[self._thrust]
        self._min_thrust, self._max_thrust = min(self._min_thrust, thrust), max(self._max_thrust, thrust)
        self._max_torque = max(self._max_torque, *(abs(row[k]) for k in self._torque))
        self._bound_value = row[self._bound]
        if self._yaw is not None:
            self._final_yaw = abs(row[self._yaw])
        if self._limits is not None:
            # a row's count is of the step that ends there: an estimate for its whole span
            if self._previous_t is not None and row[self._limits] > 0.0:
                self._limit_time += t - self._previous_t
            self._previous_t = t
        self._rows_certificate.append(row)

    def finish(self, complete):
        pass

    def summary(self) -> Summary:
        settled = self._steady_t is not None
        settling = (self._steady_t - self._t0 if self._ever_outside else 0.0) if settled else math.nan
        nan = math.nan
        certificate = self.certificate if self.certificate is not None and self.certificate.steps else \
            self._rows_certificate
        limit_time = self._limit_time if self._limits is not None else nan
        if self.certificate is not None and getattr(self.certificate, "limit_time", None) is not None:
            limit_time = self.certificate.limit_time
        return Summary(
            duration=float(self._t - self._t0), settle_tolerance=self.settle_tolerance, settling_time=settling,
            rms_position_error=math.sqrt(self._square_sum / max(self.rows, 1)),
            max_position_error=self._max_error, final_position_error=self._final_error,
            steady_rms_position_error=math.sqrt(self._steady_square_sum / self._steady_rows) if settled else nan,
            steady_max_position_error=self._steady_max if settled else nan,
            final_yaw_error=self._final_yaw,
            steady_max_yaw_error=self._steady_max_yaw if settled and self._yaw is not None else nan,
            min_thrust=self._min_thrust, max_thrust=self._max_thrust, thrust_bound=self._bound_value,
            max_torque=self._max_torque, time_at_limits=limit_time, verdict=certificate.verdict(),
            thrust_limit=self.context.thrust_limit, thrust_limit_source=self.context.thrust_limit_source,
            pinned=self._pinned(), start_altitude=self._z_start, lowest_altitude=self._z_low,
            final_altitude=self._z_end, reference_lowest_altitude=self._z_ref_low,
            initial_position_error=self._initial_error, on_ground=self._on_ground, estimates=self._final_estimates(),
            true_error=self._true is not None)

    def _final_estimates(self) -> tuple:
        return tuple(FinalEstimate(estimate.column.rsplit(".", 1)[-1], value, estimate.truth, estimate.unit)
                     for (estimate, _), value in zip(self._estimates, self._estimate_values) if value is not None)

    def _pinned(self) -> tuple:
        duration = self._t - self._t0
        out = []
        for (estimate, _), (low_time, high_time) in zip(self._estimates, self._pinned_time):
            for time, bound, name, high in ((low_time, estimate.low, estimate.low_name, False),
                                            (high_time, estimate.high, estimate.high_name, True)):
                if time <= 0.0 or not duration > 0:
                    continue
                truth = estimate.truth
                if isinstance(truth, tuple):  # a vector in a ball: its norm against the radius
                    truth = math.sqrt(sum(v * v for v in truth))
                outside = truth is not None and (truth > bound if high else truth < bound)
                suggestion = (truth * PIN_MARGIN if high else truth / PIN_MARGIN) if outside else None
                out.append(PinnedEstimate(name, bound, time, time / duration, truth, suggestion, estimate.what))
        return tuple(out)

    def metrics(self) -> dict:
        """The sweep table's metric columns."""
        return self.summary().metrics()


def _fed(result, prefix: str, settle_tolerance: float = SETTLE_TOLERANCE) -> MetricsRecorder:
    """A MetricsRecorder fed the rows of recorded columns (``result[name]`` gives a column)."""
    names = list(result.dtype.names if hasattr(result, "dtype") else result.keys())
    recorder = MetricsRecorder(prefix, settle_tolerance)
    recorder.start(names)
    for row in zip(*(np.asarray(result[n], dtype=float).tolist() for n in names)):
        recorder.append(row)
    return recorder


def summarize(result, prefix: str = "controller.", settle_tolerance: float = SETTLE_TOLERANCE) -> Summary:
    """The summary of recorded columns (a structured array, a dict, or a result CSV's columns)."""
    return _fed(result, prefix, settle_tolerance).summary()


def run_metrics(result, settle_tolerance: float = SETTLE_TOLERANCE, prefix: str = "controller.") -> dict:
    """The sweep metrics of recorded columns."""
    return _fed(result, prefix, settle_tolerance).metrics()
