"""The quadrotor plant: state, inputs held constant over a step, outputs.

Frames and conventions (see also ``rotations``): world frame W with e3 up, body
frame B; ``R_WB`` maps body to world; quaternions are (w, x, y, z) of the same
rotation; Euler angles are (roll, pitch, yaw), ZYX, R = Rz(yaw) Ry(pitch) Rx(roll).
Units: m, m/s, rad, rad/s, s, N, N·m; the thrust input T is scaled by k_T.
The commanded thrust and torque reach the rigid body through the actuator model of
``PlantParameters.actuator_model`` (``actuators``): ``ideal`` (the default, the paper's
model) or ``rotors`` (four rotors with speed limits and motor lag).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .actuators import make_actuator
from .dynamics import make_kernel
from .errors import PlantInputError, PlantStepError, finite_float, finite_vector
from .integrator import make_stepper, substep_count
from .parameters import PlantParameters
from .rotations import GIMBAL_LOCK_THRESHOLD, euler_to_quat, matrix_to_euler, quat_to_matrix

__all__ = ["MAX_SUBSTEPS", "QuadrotorPlant", "PlantOutputs", "STATE_FORMAT", "QUATERNION_NORM_TOLERANCE"]

#: Tag and version that open every tuple returned by ``QuadrotorPlant.get_state``.
STATE_FORMAT = ("quadrotor-plant-state", 1)

#: A quaternion given to ``reset`` may have a norm off 1 by this much (it is then normalised).
QUATERNION_NORM_TOLERANCE = 1e-6

_ZERO3 = (0.0, 0.0, 0.0)
MAX_SUBSTEPS = 100_000  # sub-steps one advance may take (about a second of work): h / max_substep above it is refused
_isfinite = math.isfinite
_INF = math.inf


class PlantOutputs(NamedTuple):
    """All outputs at one instant (see the ``QuadrotorPlant`` properties of the same names)."""

    time: float
    p_W: tuple
    v_W: tuple
    R_WB: tuple
    q_WB: tuple
    rpy: tuple
    w_B: tuple
    specific_force_B: tuple
    rotor_speeds: tuple = (0.0, 0.0, 0.0, 0.0)


def _vector3(name, value):
    # Fast path for the common case (a tuple/list of three finite floats); full checks otherwise.
    try:
        a, b, c = value
        a = float(a)
        b = float(b)
        c = float(c)
    except (TypeError, ValueError):
        return finite_vector(name, value, 3)
    if _isfinite(a + b + c) or (_isfinite(a) and _isfinite(b) and _isfinite(c)):
        return (a, b, c)
    return finite_vector(name, value, 3)


class QuadrotorPlant:
    """Quadrotor rigid body, m p̈ = k_T T R e3 - m g e3 + f_dist, Ṙ = R S(ω), J ω̇ = -ω × Jω + τ + τ_dist.

    ``advance(h, thrust, torque, ...)`` moves the state from t to t + h with the inputs held
    constant (zero-order hold), using n = ceil(h / max_substep) equal RKMK4 sub-steps (see
    ``integrator``), so that the result does not depend on how a span is split into calls
    as long as the pieces are multiples of ``max_substep``.

    The thrust and torque inputs are commands to the actuator model (``actuators``): with
    ``ideal`` they are applied as given (up to the optional limits) and held over the step;
    with ``rotors`` they set the rotor speed commands, and the rotor speeds follow with the
    motor lag, integrated exactly inside the step (the rotor speeds are part of the state).

    The plant starts at rest at the origin, level, with zero inputs; see ``reset``.
    """

    def __init__(self, params: PlantParameters | None = None):
        if params is None:
            params = PlantParameters()
        elif not isinstance(params, PlantParameters):
            raise TypeError(f"params must be PlantParameters, got {type(params).__name__}")
        self._params = params
        self._step = make_stepper(params)
        self._kernel = make_kernel(params)
        self._actuator = make_actuator(params)
        self._fast_inputs = getattr(self._actuator, "substep_inputs", None)
        self._h_max = params.max_substep
        self._inv_m = 1.0 / params.mass
        self._kT_m = params.thrust_coefficient / params.mass
        self._g = params.gravity
        self._drag_m = tuple(d / params.mass for d in params.drag_coefficients)
        self._has_drag = any(params.drag_coefficients)
        self.reset()

    # ------------------------------------------------------------------ set-up

    @property
    def params(self) -> PlantParameters:
        return self._params

    def reset(self, position=_ZERO3, velocity=_ZERO3, euler=None, quaternion=None, omega=_ZERO3, time=0.0):
        """Set the initial condition and zero the inputs.

        position : p_W, m;  velocity : v_W, m/s (world frame);  omega : ω_B, rad/s (body frame).
        Attitude: either ``euler = (roll, pitch, yaw)`` (rad, ZYX) or ``quaternion = (w, x, y, z)``
        (body-to-world; its norm may differ from 1 by ``QUATERNION_NORM_TOLERANCE``, it is
        normalised), not both; neither means level with zero yaw.  ``time`` is the start time, s.
        The actuator goes back to its initial state: with ``rotors``, all rotors at the hover speed
        (``actuators.hover_rotor_speed``: thrust m g, zero torque), so a hover start does not drop.
        """
        p = finite_vector("position", position)
        v = finite_vector("velocity", velocity)
        w = finite_vector("omega", omega)
        t = finite_float("time", time)
        if euler is not None and quaternion is not None:
            raise PlantInputError("give the initial attitude as euler or as quaternion, not both", "euler", euler)
        if quaternion is not None:
            q = finite_vector("quaternion", quaternion, 4)
            norm = math.sqrt(sum(c * c for c in q))
            if not abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE:
                raise PlantInputError(
                    f"quaternion = {q!r} has norm {norm!r}: it must be a unit quaternion (w, x, y, z)",
                    "quaternion",
                    quaternion,
                )
            q = tuple(c / norm for c in q)
        elif euler is not None:
            q = euler_to_quat(finite_vector("euler", euler))
        else:
            q = (1.0, 0.0, 0.0, 0.0)
        self._x = p + v + q + w
        self._time = t
        self._time_error = 0.0
        self._actuator.reset()
        self.set_inputs(0.0, _ZERO3)

    def set_time(self, time) -> None:
        """Set t, s (e.g. to the communication point a co-simulation master gives), leaving the state.

        The dynamics do not depend on t; it only labels the state (``time``, ``get_state``, messages).
        """
        self._time = time if type(time) is float and _isfinite(time) else finite_float("time", time)
        self._time_error = 0.0

    def _stage_inputs(self, wrench):
        """Kernel input u for an applied wrench (T, τ_B) under the latched disturbances."""
        T, (tx, ty, tz) = wrench
        ex, ey, ez, sx, sy, sz = self._e
        return (self._kT_m * T, ex, ey, ez, tx + sx, ty + sy, tz + sz)

    # ------------------------------------------------------------------ stepping

    def set_inputs(self, thrust, torque, disturbance_force=_ZERO3, disturbance_torque=_ZERO3) -> None:
        """Latch the inputs (held until the next call): thrust T, torque τ_B (N·m),
        disturbance force f_dist_W (N, world) and torque τ_dist_B (N·m, body).

        NaN/Inf or malformed inputs raise ``PlantInputError`` naming the input (e.g. ``torque[2]``),
        leaving the previous inputs in place.
        """
        T = thrust if type(thrust) is float and _isfinite(thrust) else finite_float("thrust", thrust)
        tau = _vector3("torque", torque)
        fd = _ZERO3 if disturbance_force is _ZERO3 else _vector3("disturbance_force", disturbance_force)
        td = _ZERO3 if disturbance_torque is _ZERO3 else _vector3("disturbance_torque", disturbance_torque)
        actuator = self._actuator
        actuator.command(T, tau)
        self._inputs = (T, tau, fd, td)
        inv_m = self._inv_m
        self._e = (fd[0] * inv_m, fd[1] * inv_m, fd[2] * inv_m - self._g, td[0], td[1], td[2])
        # With a time-invariant actuator the stage inputs are the same for the whole hold.
        self._u = self._stage_inputs(actuator.applied()) if actuator.time_invariant else None

    def _substep_inputs(self, h):
        """Kernel inputs at the start, middle and end of the next sub-step of a time-varying actuator
        (which it advances by h)."""
        w0, wh, w1 = self._actuator.substep(h)
        return self._stage_inputs(w0), self._stage_inputs(wh), self._stage_inputs(w1)

    def advance(self, h, thrust, torque, disturbance_force=_ZERO3, disturbance_torque=_ZERO3) -> None:
        """Advance from t to t + h (h > 0, s) with the given inputs held constant over the step.

        The span is integrated in n = ceil(h / max_substep) equal sub-steps.  If the step
        fails (non-finite state, e.g. from absurd torques), ``PlantStepError`` is raised and
        state, time and inputs are left as they were.
        """
        if not (type(h) is float and 0.0 < h < _INF):
            h = finite_float("h", h)
            if not h > 0.0:
                raise PlantInputError(f"h = {h!r} must be positive", "h", h)
        if h > self._h_max * MAX_SUBSTEPS:
            raise PlantInputError(f"h = {h!r} s is more than {MAX_SUBSTEPS} sub-steps of max_substep = "
                                  f"{self._h_max!r} s: bounded work per call", "h", h)
        actuator = self._actuator
        previous_inputs = self._inputs
        previous_actuator = () if actuator.time_invariant else actuator.get_state()
        self.set_inputs(thrust, torque, disturbance_force, disturbance_torque)
        step = self._step
        x = self._x
        u = self._u
        try:
            if h <= self._h_max:  # one sub-step (the common case of a master step ≤ max_substep)
                if u is not None:
                    x = step(x, h, u, u, u)
                elif self._fast_inputs is not None:
                    x = step(x, h, *self._fast_inputs(h, self._e))
                else:
                    x = step(x, h, *self._substep_inputs(h))
            else:
                n = substep_count(h, self._h_max)
                hs = h / n
                if u is not None:
                    for _ in range(n):
                        x = step(x, hs, u, u, u)
                else:
                    inputs = self._fast_inputs
                    e = self._e
                    if inputs is None:
                        for _ in range(n):
                            x = step(x, hs, *self._substep_inputs(hs))
                    else:
                        for _ in range(n):
                            x = step(x, hs, *inputs(hs, e))
            ok = _isfinite(sum(x)) or all(map(_isfinite, x))
        except (ValueError, OverflowError, ZeroDivisionError):
            ok = False
        if not ok:
            message = (
                f"the step of h = {h!r} s from t = {self._time!r} s gave a non-finite state "
                f"(thrust = {self._inputs[0]!r}, torque = {self._inputs[1]!r}); state left unchanged"
            )
            self.set_inputs(*previous_inputs)
            actuator.set_state(previous_actuator)
            raise PlantStepError(message, "h", h)
        self._x = x
        # Compensated (Kahan) sum, so that t after many steps is the sum of the h to about 1 ulp
        # and does not depend on how a span was split.
        y = h - self._time_error
        t = self._time + y
        self._time_error = (t - self._time) - y
        self._time = t

    # ------------------------------------------------------------------ outputs

    @property
    def time(self) -> float:
        """t, s: the start time plus the sum of the steps taken (compensated summation)."""
        return self._time

    @property
    def p_W(self) -> tuple:
        """Position in the world frame, m."""
        return self._x[0:3]

    @property
    def v_W(self) -> tuple:
        """Velocity in the world frame, m/s."""
        return self._x[3:6]

    @property
    def q_WB(self) -> tuple:
        """Unit quaternion (w, x, y, z), body to world.  Its sign follows the motion continously
        (it is not forced to w ≥ 0), so the output has no jumps."""
        return self._x[6:10]

    @property
    def R_WB(self) -> tuple:
        """Rotation matrix body to world, nested tuples (rows)."""
        return quat_to_matrix(self._x[6:10])

    @property
    def rpy(self) -> tuple:
        """(roll, pitch, yaw), rad, ZYX convention: R_WB = Rz(yaw) Ry(pitch) Rx(roll)."""
        return matrix_to_euler(quat_to_matrix(self._x[6:10]))

    @property
    def w_B(self) -> tuple:
        """Body angular velocity ω_B, rad/s."""
        return self._x[10:13]

    @property
    def inputs(self) -> tuple:
        """The latched commanded inputs (T, τ_B, f_dist_W, τ_dist_B)."""
        return self._inputs

    @property
    def applied_wrench(self) -> tuple:
        """(T, τ_B) applied now, after the actuator model: T in the units of the thrust input
        (the force along body z is k_T T), τ_B in N·m.  ``ideal``: the latched command after the
        limits; ``rotors``: what the rotors produce at their current speeds."""
        return self._actuator.applied()

    @property
    def rotor_speeds(self) -> tuple:
        """(w1, w2, w3, w4), rad/s, the rotor speeds now (``rotors``; zeros with ``ideal``)."""
        return self._actuator.rotor_speeds()

    def accelerations(self) -> tuple:
        """(p̈_W in m/s², ω̇_B in rad/s²) at the current state under the latched inputs."""
        _, _, _, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = self._x
        a = self._kernel(qw, qx, qy, qz, vx, vy, vz, wx, wy, wz, self._stage_inputs(self._actuator.applied()))
        return a[:3], a[3:]

    @property
    def specific_force_B(self) -> tuple:
        """Accelerometer reading, body frame, m/s²: Rᵀ (p̈ + g e3).

        Evaluated at the current state with the latched inputs (those of the last ``advance`` or
        ``set_inputs``; zero after ``reset``), so that it reads (0, 0, g) in hover and 0 in free fall.
        """
        (ax, ay, az), _ = self.accelerations()
        az += self._g
        R = quat_to_matrix(self._x[6:10])
        return (
            R[0][0] * ax + R[1][0] * ay + R[2][0] * az,
            R[0][1] * ax + R[1][1] * ay + R[2][1] * az,
            R[0][2] * ax + R[1][2] * ay + R[2][2] * az,
        )

    @property
    def rotational_energy(self) -> float:
        """½ ωᵀ J ω, J."""
        J = self._params.inertia
        w = self._x[10:13]
        return 0.5 * sum(w[i] * J[i][j] * w[j] for i in range(3) for j in range(3))

    @property
    def angular_momentum_W(self) -> tuple:
        """R J ω, world frame, N·m·s."""
        J = self._params.inertia
        w = self._x[10:13]
        h_B = tuple(J[i][0] * w[0] + J[i][1] * w[1] + J[i][2] * w[2] for i in range(3))
        R = quat_to_matrix(self._x[6:10])
        return tuple(R[i][0] * h_B[0] + R[i][1] * h_B[1] + R[i][2] * h_B[2] for i in range(3))

    def outputs(self) -> PlantOutputs:
        """All outputs at once."""
        return PlantOutputs(
            self._time, self.p_W, self.v_W, self.R_WB, self.q_WB, self.rpy, self.w_B, self.specific_force_B,
            self.rotor_speeds,
        )

    def output_vector(self) -> tuple:
        """All outputs as one flat tuple of 37 floats, computed in one pass (for co-simulation adapters):
        p_W (3), v_W (3), R_WB row by row (9), q_WB (4), rpy (3), w_B (3), specific_force_B (3),
        applied thrust, applied torque (3), rotor speeds (4), actuator channels at a limit.

        Same values as the properties of those names: p, v, R, q, rpy and ω bit for bit; the
        specific force is evaluated in the form k_T T/m e3 + Rᵀ f_dist/m - diag(d/m) Rᵀ v, equal to
        Rᵀ (p̈ + g e3) up to round-off.
        """
        px, py, pz, vx, vy, vz, w, x, y, z, wx, wy, wz = self._x
        # R_WB, as quat_to_matrix
        xx = x * x
        yy = y * y
        zz = z * z
        xy = x * y
        xz = x * z
        yz = y * z
        qwx = w * x
        qwy = w * y
        qwz = w * z
        r00 = 1.0 - 2.0 * (yy + zz)
        r01 = 2.0 * (xy - qwz)
        r02 = 2.0 * (xz + qwy)
        r10 = 2.0 * (xy + qwz)
        r11 = 1.0 - 2.0 * (xx + zz)
        r12 = 2.0 * (yz - qwx)
        r20 = 2.0 * (xz - qwy)
        r21 = 2.0 * (yz + qwx)
        r22 = 1.0 - 2.0 * (xx + yy)
        # ZYX angles, as matrix_to_euler
        cp = math.hypot(r00, r10)
        if cp > GIMBAL_LOCK_THRESHOLD:
            roll, pitch, yaw = math.atan2(r21, r22), math.atan2(-r20, cp), math.atan2(r10, r00)
        else:
            roll, pitch, yaw = matrix_to_euler(((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)))
        actuator = self._actuator
        T, (tx, ty, tz) = actuator.applied()
        fx, fy, fz = self._inputs[2]
        inv_m = self._inv_m
        fx *= inv_m
        fy *= inv_m
        fz *= inv_m
        sx = r00 * fx + r10 * fy + r20 * fz
        sy = r01 * fx + r11 * fy + r21 * fz
        sz = r02 * fx + r12 * fy + r22 * fz + self._kT_m * T
        if self._has_drag:
            dx, dy, dz = self._drag_m
            sx -= dx * (r00 * vx + r10 * vy + r20 * vz)
            sy -= dy * (r01 * vx + r11 * vy + r21 * vz)
            sz -= dz * (r02 * vx + r12 * vy + r22 * vz)
        return (px, py, pz, vx, vy, vz, r00, r01, r02, r10, r11, r12, r20, r21, r22, w, x, y, z,
                roll, pitch, yaw, wx, wy, wz, sx, sy, sz, T, tx, ty, tz, *actuator.rotor_speeds(),
                float(actuator.saturated))

    @property
    def actuators_at_limit(self) -> int:
        """Actuator channels at a limit under the latched command: rotors whose speed command is clipped
        (``rotors``), or thrust and torque axes clipped by the limits (``ideal``)."""
        return self._actuator.saturated

    # ------------------------------------------------------------------ save / restore

    def get_state(self) -> tuple:
        """Everything needed to continue bit-identically, as a plain picklable tuple:
        (format tag, version, actuator model, (time, time compensation), 13 state floats
        (p, v, q, ω), latched inputs (T, τ, f_dist, τ_dist), actuator state (``rotors``: the four
        rotor speeds))."""
        T, tau, fd, td = self._inputs
        return (
            *STATE_FORMAT,
            self._actuator.model,
            (self._time, self._time_error),
            self._x,
            (T, tau, fd, td),
            self._actuator.get_state(),
        )

    def set_state(self, state) -> None:
        """Restore a tuple from ``get_state`` (of a plant with the same actuator model)."""
        try:
            tag, version, model, time, x, inputs, actuator_state = state
            x = tuple(x)
        except (TypeError, ValueError):
            raise PlantInputError("state is not a tuple from QuadrotorPlant.get_state", "state", state) from None
        if (tag, version) != STATE_FORMAT:
            raise PlantInputError(f"state has format {(tag, version)!r}, expected {STATE_FORMAT!r}", "state", state)
        if model != self._actuator.model:
            raise PlantInputError(
                f"state was saved with actuator model {model!r}, this plant uses {self._actuator.model!r}",
                "state",
                state,
            )
        if len(x) != 13:
            raise PlantInputError(f"state vector has {len(x)} entries, expected 13 (p, v, q, ω)", "state", x)
        x = tuple(finite_float(f"state[{i}]", c) for i, c in enumerate(x))
        if abs(math.sqrt(sum(c * c for c in x[6:10])) - 1.0) > 1e-12:
            raise PlantInputError(f"state quaternion {x[6:10]!r} is not a unit quaternion", "state", x)
        try:
            time, time_error = time
        except (TypeError, ValueError):
            raise PlantInputError(f"state time {time!r} must be a pair (time, compensation)", "time", time) from None
        time = finite_float("time", time)
        time_error = finite_float("time", time_error)
        previous = (self._inputs, self._actuator.get_state())
        try:
            self.set_inputs(*inputs)
            self._actuator.set_state(actuator_state)
        except (PlantInputError, TypeError):
            self.set_inputs(*previous[0])
            self._actuator.set_state(previous[1])
            raise
        self._x = x
        self._time = time
        self._time_error = time_error
