"""The certificate's verdict: V checked at every step, and whether the run is inside the model it is proven for.

The controller's Lyapunov function V decreases along the closed loop of the
paper's model: the ideal plant (thrust and torque applied as commanded, no
drag, no limits, no disturbance) with the controller's own m, J, k_T and g,
under the continuous law. A run is *inside the certified model* when its
plant is that model; the controller is then sampled at the communication
step and its command held over the step. Outside it (rotors, drag, limits,
a plant that differs from the controller's model, wind, noise, delay), V
is a diagnostic: a rise there says where the departure shows, not that the
law is wrong.

An unknown of the kind the controller estimates (a constant force with
adaptive_force, an isotropic drag with adaptive_drag, m/k_T with
adaptive_thrust), inside the estimate's set, keeps the run inside the model,
but its certificate is then an identity with the estimates' error, dV/dt =
-W + Psi.eps (docs/controller.md sections 6 and 9): a rise of V is not a
violation there, and the verdict says "estimated".

A step k -> k + 1 counts as a rise when V_(k+1) - V_k > ATOL + RTOL max(V_k, V_(k+1))
(round-off in V is relative to its size, and near V = 0 absolute) and
V_(k+1) > V_FLOOR. The floor is the sampled law's, not round-off: the held
command departs from the continuous law by O(h) over a step, and along a
moving reference that keeps V from reaching 0. Started on the Crazyflie
waypoint mission's reference (V(0) = 0) at 1 ms, V climbs to 6.9e-9 (a
position error of 3e-5 m) and stays there. Rises below the floor, and rises
within the tolerance, are counted apart and reported, with how far V ended
above its minimum: on the figure-eight V settles near 1e-11 and then creeps
up within the tolerance, which the verdict says rather than calling V
non-increasing.
"""

from __future__ import annotations

import enum
import math
from types import MappingProxyType
from typing import Mapping, NamedTuple

__all__ = ["ATOL", "RTOL", "V_FLOOR", "CertificateMonitor", "Label", "ModelCheck", "Verdict", "certified_model",
           "model_departures", "switched_on"]

ATOL = 1e-12  # V is dimensionless; below this, a change is round-off whatever V's size
RTOL = 1e-9  # relative round-off of V evaluated at the sampled state
V_FLOOR = 1e-8  # below it, the zero-order hold's O(h) departure decides V (about 1e-4 m of position error)
_RELATIVE_MATCH = 1e-9  # the plant's m, J, k_T, g equal the controller's to this


def _differs(a, b) -> bool:
    return abs(float(a) - float(b)) > _RELATIVE_MATCH * max(abs(float(a)), abs(float(b)), 1e-300)


def switched_on(value) -> bool:
    """A Boolean parameter's value as the SSP, a SPEC or the command line may give it: True, "true" or 1."""
    return value in (True, "true", 1)


def _vector3(get, name: str) -> list[float]:
    return [float(get(f"{name}[{k}]", 0.0)) for k in (1, 2, 3)]


def _isotropic(values) -> bool:
    return all(not _differs(x, values[0]) for x in values[1:])


def _triple(x) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in x) + ")"


class ModelCheck(NamedTuple):
    """How a run's plant relates to the model the law is certified for."""

    departures: tuple  # how it leaves the model (empty: inside it)
    estimated: tuple  # the unknowns inside the model that the controller's estimators take in (docs/controller.md 6, 9)
    # what each estimate should reach on this plant, where the plant says: thrust_ratio_estimate (m/k_T over
    # the controller's), drag_estimate (N s/m, the isotropic drag it is not told), force_estimate (N, world)
    truths: Mapping = MappingProxyType({})
    measurement_differs: bool = False  # noise or a delay: what the controller is told is not the true state


def certified_model(values: Mapping[str, object], *, controller: str = "controller.", plant: str = "plant.",
                    wind: bool = False) -> ModelCheck:
    """Where the run's plant stands against the certified model: its departures, and what is estimated.

    ``values``: every parameter and unconnected input of the run, qualified (``plant.mass``). ``wind``:
    the run drives time-varying disturbance inputs (a sweep's gusts). An unknown of the kind an
    estimator takes in (a constant force with adaptive_force, an isotropic drag with adaptive_drag,
    the thrust scale m/k_T with adaptive_thrust), inside the estimate's set, keeps the run inside the
    model: its certificate is then the identity dV/dt = -W + Psi.eps of section 9 (V_a of section 6),
    not a decrease of V.
    """
    def get(name, default=None):
        return values.get(name, default)

    out: list[str] = []
    estimated: list[str] = []
    truths: dict = {}
    if str(get(f"{plant}actuator_model", "ideal")) != "ideal":
        out.append("rotor-level actuators (speed limits, motor lag)")
    if switched_on(get(f"{plant}thrust_limits")):
        out.append("thrust limits")
    if switched_on(get(f"{plant}torque_limits")):
        out.append("torque limits")

    # linear drag: in the model when the controller knows the plant's (its drag[k]), or when what it does not
    # know is an isotropic drag the drag estimate takes in; angular drag never is
    drag = _vector3(get, f"{plant}drag")
    known = _vector3(get, f"{controller}drag")
    unknown = [d - c for d, c in zip(drag, known)]
    if _isotropic(unknown):
        truths["drag_estimate"] = max(unknown[0], 0.0)
    if any(_differs(d, c) for d, c in zip(drag, known)):
        missing = "drag the controller does not know" if not any(known) else "drag other than the controller's"
        if not switched_on(get(f"{controller}adaptive_drag")):
            out.append(missing)
        else:
            largest = float(get(f"{controller}drag_estimate_max", math.inf))
            if not _isotropic(unknown):
                out.append(f"{missing}, not isotropic {_triple(unknown)} N s/m (the drag estimate takes an "
                           "isotropic drag)")
            elif unknown[0] < 0.0:
                out.append(f"{missing}: {unknown[0]:.4g} N s/m less than it knows (the drag estimate is at least 0)")
            elif unknown[0] > largest * (1 + _RELATIVE_MATCH):
                out.append(f"{missing}: {unknown[0]:.4g} N s/m, beyond drag_estimate_max = {largest:.4g} N s/m")
            else:
                estimated.append(f"{missing} ({unknown[0]:.4g} N s/m), by the drag estimate")
    if any(x != 0.0 for x in _vector3(get, f"{plant}angular_drag")):
        out.append("angular drag")

    # forces: the disturbance input and what the drag makes of the wind (f = d (w - v) with an isotropic d)
    force = _vector3(get, f"{plant}disturbance_force")
    steady_wind = [a + b for a, b in zip(_vector3(get, f"{plant}wind_velocity"), _vector3(get, f"{plant}wind"))]
    constant = True
    if any(drag) and any(steady_wind):
        if _isotropic(drag):
            force = [f + drag[0] * w for f, w in zip(force, steady_wind)]
        else:
            out.append("a steady wind on a drag that is not isotropic (a force that turns with the vehicle)")
            constant = False
    if wind or (any(drag) and any(x > 0.0 for x in _vector3(get, f"{plant}wind_gust_std"))):
        out.append("wind gusts (a force that varies)")
        constant = False
    if constant:
        truths["force_estimate"] = tuple(force)
    if any(force):
        size = math.sqrt(sum(f * f for f in force))
        what = f"a constant force {_triple(force)} N"
        largest = float(get(f"{controller}force_estimate_max", math.inf))
        if not switched_on(get(f"{controller}adaptive_force")):
            out.append(f"{what} (adaptive_force is off)")
        elif size > largest * (1 + _RELATIVE_MATCH):
            out.append(f"{what}, |f| = {size:.4g} N beyond force_estimate_max = {largest:.4g} N")
        else:
            estimated.append(f"{what}, by the force estimate")
    if any(d != 0.0 for d in _vector3(get, f"{plant}disturbance_torque")):
        out.append("a disturbance torque")

    # the measurement
    noisy = [name for name in ("position", "velocity", "attitude", "omega")
             if any(x > 0.0 for x in _vector3(get, f"{plant}{name}_noise_std"))]
    if noisy:
        out.append(f"measurement noise ({', '.join(noisy)})")
    delay = float(get(f"{plant}measurement_delay", 0.0))
    if delay > 0.0:
        out.append(f"a measurement delay of {delay:g} s")
    if switched_on(get(f"{plant}ground")):
        out.append("a ground plane (contact when the vehicle reaches it)")

    # the constants: m/k_T is estimated with the adaptive thrust, within its interval
    adaptive_thrust = switched_on(get(f"{controller}adaptive_thrust"))
    mismatched = {}
    for name, label in (("mass", "mass"), ("k_T", "thrust gain k_T"), ("gravity", "gravity")):
        a, b = get(f"{plant}{name}"), get(f"{controller}{name}")
        if a is not None and b is not None and _differs(a, b):
            mismatched[name] = f"plant {label} {float(a):g}, the controller's {float(b):g}"
    if adaptive_thrust:
        try:
            ratio = ((float(get(f"{plant}mass")) / float(get(f"{plant}k_T")))
                     / (float(get(f"{controller}mass")) / float(get(f"{controller}k_T"))))
        except (TypeError, ValueError, ZeroDivisionError):
            ratio = math.nan
        if math.isfinite(ratio):
            truths["thrust_ratio_estimate"] = ratio
        low = float(get(f"{controller}thrust_ratio_min", 0.0))
        high = float(get(f"{controller}thrust_ratio_max", math.inf))
        scale = f"the thrust scale m/k_T {ratio:.4g} times the controller's"
        if math.isfinite(ratio) and low * (1 - _RELATIVE_MATCH) <= ratio <= high * (1 + _RELATIVE_MATCH):
            estimated.append(f"{scale}, by the adaptive thrust")
            mismatched.pop("k_T", None)
            # the mass also divides the forces of the law (known drag d/m): it is estimated only without them
            if "mass" in mismatched and not any(known):
                mismatched.pop("mass")
        elif math.isfinite(ratio):
            out.append(f"{scale}, outside [thrust_ratio_min, thrust_ratio_max] = [{low:g}, {high:g}]")
    out.extend(mismatched.values())
    inertia = [(get(f"{plant}inertia[{i},{j}]"), get(f"{controller}inertia[{i},{j}]"))
               for i in (1, 2, 3) for j in (1, 2, 3)]
    if all(a is not None and b is not None for a, b in inertia) and any(_differs(a, b) for a, b in inertia):
        out.append("plant inertia differs from the controller's")
    return ModelCheck(tuple(out), tuple(estimated), MappingProxyType(truths), bool(noisy) or delay > 0.0)


def model_departures(values: Mapping[str, object], *, controller: str = "controller.", plant: str = "plant.",
                     wind: bool = False) -> list[str]:
    """How the run's plant differs from the model the law is certified for (empty: inside it); see
    :func:`certified_model`, which also says what the estimators take in."""
    return list(certified_model(values, controller=controller, plant=plant, wind=wind).departures)


class Label(str, enum.Enum):
    """The verdict in one phrase, for tables and plots (a ``str``: the table stores its value)."""

    HOLDS = "holds"
    VIOLATED = "VIOLATED"
    # inside the model with an unknown the estimators take in: V obeys dV/dt = -W + Psi.eps, and may rise
    ESTIMATED_NON_INCREASING = "estimated, V non-increasing"
    ESTIMATED_ROSE = "estimated, V rose"
    OUTSIDE_NON_INCREASING = "outside model, V non-increasing"
    OUTSIDE_ROSE = "outside model, V rose"

    @property
    def non_increasing(self) -> bool:
        """V rose at no step beyond the tolerance, inside the certified model or outside it."""
        return self in (Label.HOLDS, Label.ESTIMATED_NON_INCREASING, Label.OUTSIDE_NON_INCREASING)

    @property
    def violated(self) -> bool:
        """V rose where the certificate says it cannot: inside the model, with nothing estimated."""
        return self is Label.VIOLATED

    def __str__(self) -> str:
        return self.value


class Verdict(NamedTuple):
    steps: int  # step-to-step changes checked
    rises: int  # of them, rises beyond the tolerance to a V above V_FLOOR: the violations
    largest_rise: float  # the largest V_(k+1) - V_k (negative when V fell at every step)
    largest_rise_time: float  # t_(k+1) of that step
    V0: float
    V_end: float
    departures: tuple  # how the run leaves the certified model (empty: inside it)
    floor_rises: int = 0  # rises beyond the tolerance to a V at or below V_FLOOR (not counted above)
    floor_V: float = 0.0  # the largest V at or below V_FLOOR that a rise of either kind led to
    small_rises: int = 0  # rises within the tolerance (round-off, or below it)
    V_min: float = math.nan  # the smallest V of the run, and when
    V_min_time: float = math.nan
    estimated: tuple = ()  # the unknowns the estimators take in (see certified_model)

    @property
    def inside(self) -> bool:
        return not self.departures

    @property
    def estimating(self) -> bool:
        """Inside the model, with an unknown the estimators take in: V's rises are the estimates' error."""
        return self.inside and bool(self.estimated)

    @property
    def holds(self) -> bool:
        return self.rises == 0

    @property
    def label(self) -> Label:
        """One phrase for tables and plots: holds, VIOLATED, or the diagnostic's outcome outside the model."""
        if self.estimating:
            return Label.ESTIMATED_NON_INCREASING if self.holds else Label.ESTIMATED_ROSE
        if self.inside:
            return Label.HOLDS if self.holds else Label.VIOLATED
        return Label.OUTSIDE_NON_INCREASING if self.holds else Label.OUTSIDE_ROSE

    @property
    def grew_from_minimum(self) -> bool:
        """V ended visibly above its minimum (by more than round-off)."""
        return (math.isfinite(self.V_min) and self.V_end - self.V_min > ATOL + RTOL * self.V_end
                and self.V_end > 1.001 * self.V_min)

    def ratio(self) -> str:
        if self.V0 <= ATOL:  # a ratio of round-off means nothing
            return f"V(0) = {self.V0:.3g}: the run starts on the reference; V(end) = {self.V_end:.3g}"
        return f"V(end)/V(0) = {self.V_end / self.V0:.3e}"

    def lines(self) -> list[str]:
        tolerance = f"tolerance {ATOL:g} + {RTOL:g} V"
        if self.holds:
            what = f"V rose beyond the {tolerance} at none of {self.steps} steps"
        else:
            what = (f"V rose beyond the {tolerance} at {self.rises} of {self.steps} steps; the largest rise is "
                    f"{self.largest_rise:.3e} at t = {self.largest_rise_time:g} s")
        if self.floor_rises:
            what += (f"; it rose beyond the tolerance at {self.floor_rises} more while at most {V_FLOOR:g}, the "
                     "sampled law's floor")
        if self.small_rises:
            what += f"; it rose within the tolerance at {self.small_rises}"
        if self.floor_rises or self.small_rises:
            what += f" (to at most {self.floor_V:.3g} below the floor)" if self.floor_V > 0 else ""
        if self.grew_from_minimum:
            times = f"{self.V_end / self.V_min:.3g} times " if self.V_min > 0 else "up from "
            what += f"; V ended at {self.V_end:.3g}, {times}its minimum {self.V_min:.3g} at t = {self.V_min_time:g} s"
        taken = f"; the estimators take in {'; '.join(self.estimated)}" if self.estimated else ""
        if self.estimating:
            return [f"Lyapunov function V: inside the certified model with estimates ({'; '.join(self.estimated)}): "
                    "the certificate is dV/dt = -W + Psi.eps (docs/controller.md sections 6 and 9), so V may rise "
                    f"while the estimates converge: {what}; {self.ratio()}"]
        if self.inside:
            head = "certificate holds" if self.holds else "certificate VIOLATED"
            return [f"Lyapunov function V: {head}: {what}; {self.ratio()}"]
        return [f"Lyapunov function V: outside the certified model ({'; '.join(self.departures)}){taken}: V is a "
                f"diagnostic here, not a certificate: {what}; {self.ratio()}"]


class CertificateMonitor:
    """A step recorder (``Master.run(every_step=["controller.lyapunov"], step_recorders=[...])``): V at every step."""

    def __init__(self, column: str = "controller.lyapunov", departures=(), limits: str | None = None,
                 estimated=()):
        self.column = column
        self.departures = tuple(departures)
        self.estimated = tuple(estimated)
        self.limits = limits  # a column counting actuator channels at a limit over the last step, if any

    def start(self, columns):
        self._k = columns.index(self.column)
        self._l = columns.index(self.limits) if self.limits in columns else None
        self.limit_time = 0.0 if self._l is not None else None
        self.steps = self.rises = 0
        self._V = self._t = None
        self.V0 = self.V_end = math.nan
        self.largest_rise, self.largest_rise_time = -math.inf, math.nan
        self.floor_rises, self.floor_V, self.small_rises = 0, 0.0, 0
        self.V_min, self.V_min_time = math.inf, math.nan

    def append(self, row):
        V = row[self._k]
        previous = self._V
        if previous is None:
            self.V0 = V
        else:
            if self._l is not None and row[self._l] > 0.0:
                self.limit_time += row[0] - self._t
            self.steps += 1
            rise = V - previous
            if rise > self.largest_rise:
                self.largest_rise, self.largest_rise_time = rise, row[0]
            if rise > ATOL + RTOL * max(V, previous) or not math.isfinite(rise):
                if V <= V_FLOOR:
                    self.floor_rises += 1
                else:
                    self.rises += 1
            elif rise > 0.0:
                self.small_rises += 1
            if rise > 0.0 and V <= V_FLOOR:
                self.floor_V = max(self.floor_V, V)
        if V < self.V_min:
            self.V_min, self.V_min_time = V, row[0]
        self._V = self.V_end = V
        self._t = row[0]

    def finish(self, complete):
        pass

    def verdict(self) -> Verdict:
        return Verdict(self.steps, self.rises, self.largest_rise, self.largest_rise_time, self.V0, self.V_end,
                       self.departures, self.floor_rises, self.floor_V, self.small_rises,
                       self.V_min if math.isfinite(self.V_min) else math.nan, self.V_min_time, self.estimated)
