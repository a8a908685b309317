"""Actuator models: the map from commanded to applied thrust and body torque.

An actuator model is the one replaceable piece between the plant's inputs and
the rigid-body dynamics.  The plant uses it through this interface only:

``command(thrust, torque_B)``
    Latch a new (finite, already validated) command, held constant until the next one.
``applied()``
    ``(T, (τx, τy, τz))`` applied right now (used for outputs such as the specific force).
``time_invariant``
    True if the applied wrench stays constant while a command is held (then the plant
    uses ``applied()`` for the whole step and does not call ``substep``).
``substep(h)``
    Advance the actuator's own state by one integrator sub-step of length h and return
    the wrench for the integrator's stages at the sub-step's start, middle and end,
    ``(w0, w_half, w1)``, each ``(T, (τx, τy, τz))``.  A model with internal dynamics (e.g.
    first-order motor lag) integrates them exactly here and reports the resulting
    time-varying wrench in the form RK4 integrates best (see ``RotorActuator``).
``substep_inputs(h, e)`` (optional, time-varying models)
    The same sub-step, returning the three kernel stage inputs directly,
    ``(T k_T / m, ex, ey, ez, τx + e[3], τy + e[4], τz + e[5])`` each, with ``e`` the plant's
    latched disturbance terms (``dynamics.stage_inputs``); the plant uses it when present,
    as it saves building the intermediate wrenches.
``rotor_speeds()``
    The four rotor speeds w_1..w_4 now, rad/s (zeros for a model without rotors).
``get_state()`` / ``set_state(state)``
    A plain tuple of floats holding everything the model carries (may be empty).
``reset()``
    Back to the initial actuator state, with a zero command.

Rotor geometry (``RotorActuator``, ``mixing_matrix``, ``allocation_matrix``)
---------------------------------------------------------------------------
Body frame x forward, y left, z up (thrust along +z).  Four rotors in an X at
distance l (``arm_length``) from the centre of mass, at the azimuths

    rotor 1: 45° (front left),  rotor 2: 135° (rear left),
    rotor 3: 225° (rear right), rotor 4: 315° (front right),

i.e. at (±a, ±a, 0) with a = l / √2.  Rotors 1 and 3 spin clockwise seen from above
(spin vector along -z), rotors 2 and 4 counter-clockwise.  Each rotor gives the thrust
f_i = k_f w_i² along +z and a drag torque of magnitude k_m w_i² that opposes its spin,
so a clockwise rotor pushes the body's yaw positively (+z) and a counter-clockwise one
negatively.  With u_i = w_i², the applied body force F = k_T T and torque τ are

    F  = k_f   ( u1 + u2 + u3 + u4)
    τx = k_f a ( u1 + u2 - u3 - u4)        (τ = Σ r_i × f_i e3 for the roll and pitch axes)
    τy = k_f a (-u1 + u2 + u3 - u4)
    τz = k_m   ( u1 - u2 + u3 - u4)

(``mixing_matrix``: u -> (F, τ)).  Its rows are orthogonal, so its inverse, the
allocation u = M⁻¹ (F, τ), is the closed form of ``allocation_matrix``.
"""

from __future__ import annotations

import math

from .errors import PlantInputError, finite_vector
from .parameters import PlantParameters

__all__ = ["IdealActuator", "RotorActuator", "ROTOR_AZIMUTHS", "ROTOR_SPIN", "allocation_matrix",
           "hover_rotor_speed", "make_actuator", "mixing_matrix", "projection_weights"]

#: Azimuth of rotors 1..4 in the body x-y plane, degrees from body x towards body y.
ROTOR_AZIMUTHS = (45.0, 135.0, 225.0, 315.0)
#: Spin of rotors 1..4 about body +z: +1 counter-clockwise seen from above, -1 clockwise.
#: The rotor's drag torque on the body is -ROTOR_SPIN[i] k_m w_i² about body z.
ROTOR_SPIN = (-1, 1, -1, 1)
_ZERO4 = (0.0, 0.0, 0.0, 0.0)
_sqrt = math.sqrt


class IdealActuator:
    """Applied = commanded, clipped to [thrust_min, thrust_max] and to ±torque_bound per body axis.

    Has no internal state; with the default (unlimited) parameters it is the identity.
    """

    model = "ideal"
    time_invariant = True

    def __init__(self, params: PlantParameters):
        self._tmin = params.thrust_min
        self._tmax = params.thrust_max
        self._bounds = params.torque_bound
        self._limited = params.has_thrust_limits or params.has_torque_bound
        self.reset()

    def reset(self) -> None:
        self.command(0.0, (0.0, 0.0, 0.0))

    def command(self, thrust: float, torque_B) -> None:
        self.saturated = 0
        if self._limited:
            clipped = min(max(thrust, self._tmin), self._tmax)
            torque = tuple(min(max(t, -b), b) for t, b in zip(torque_B, self._bounds))
            self.saturated = (clipped != thrust) + sum(a != b for a, b in zip(torque, torque_B))
            thrust, torque_B = clipped, torque
        wrench = (thrust, tuple(torque_B))
        self._wrench = wrench
        self._stages = (wrench, wrench, wrench)

    def applied(self):
        return self._wrench

    def substep(self, h: float):
        return self._stages

    def rotor_speeds(self) -> tuple:
        return _ZERO4

    def get_state(self) -> tuple:
        return ()

    def set_state(self, state) -> None:
        if tuple(state) != ():
            raise PlantInputError(f"the ideal actuator has no state, got {state!r}", "actuator_state", state)


def mixing_matrix(params: PlantParameters) -> tuple:
    """M, 4x4 nested tuples: (F, τx, τy, τz) = M (w1², w2², w3², w4²), N and N·m (see the module doc)."""
    kf = params.rotor_thrust_coefficient
    km = params.rotor_torque_coefficient
    b = kf * params.arm_length * math.sqrt(0.5)
    return ((kf, kf, kf, kf), (b, b, -b, -b), (-b, b, b, -b), (km, -km, km, -km))


def allocation_matrix(params: PlantParameters) -> tuple:
    """M⁻¹, 4x4 nested tuples: (w1², .., w4²) = M⁻¹ (F, τx, τy, τz), in closed form.

    M = D H with D = diag(k_f, k_f a, k_f a, k_m) and H a ±1 matrix with H Hᵀ = 4 I, so
    M⁻¹ = Hᵀ D⁻¹ / 4 exactly.
    """
    kf = params.rotor_thrust_coefficient
    km = params.rotor_torque_coefficient
    f = 0.25 / kf
    b = 0.25 / (kf * params.arm_length * math.sqrt(0.5))
    z = 0.25 / km
    return ((f, b, -b, z), (f, b, b, -z), (f, -b, b, z), (f, -b, -b, -z))


def hover_rotor_speed(params: PlantParameters) -> float:
    """w = sqrt(m g / (4 k_f)), clipped to [w_min, w_max]: equal speeds that carry the weight, rad/s."""
    w = math.sqrt(params.mass * params.gravity / (4.0 * params.rotor_thrust_coefficient))
    return min(max(w, params.rotor_speed_min), params.rotor_speed_max)


def _exp_moments(lam: float) -> tuple:
    """(I0, I1, I2), I_k = ∫₀¹ x^k e^(-λx) dx, to about 1e-16 absolute for λ ≥ 0."""
    if lam <= 1.0:
        # Σ_n (-λ)^n / n! / (n + k + 1): alternating, terms falling from the first, so the error is
        # below the first omitted term; the closed forms below would lose digits to cancellation.
        i0 = i1 = i2 = 0.0
        term = 1.0
        n = 0
        while abs(term) > 1e-19:
            i0 += term / (n + 1)
            i1 += term / (n + 2)
            i2 += term / (n + 3)
            n += 1
            term *= -lam / n
        return i0, i1, i2
    e = math.exp(-lam)
    if e == 0.0:
        return 1.0 / lam, 1.0 / lam / lam, 2.0 / lam / lam / lam
    return ((1.0 - e) / lam, (1.0 - e * (1.0 + lam)) / lam ** 2, (2.0 - e * (lam * lam + 2.0 * lam + 2.0)) / lam ** 3)


def projection_weights(lam: float) -> tuple:
    """Values at x = 0, 1/2, 1 of the L² projection of e^(-λx), x in [0, 1], onto the quadratics.

    The projection p has the same integrals against 1, x and x² as e^(-λx) (shifted Legendre
    coefficients a_n = (2n+1) ∫ e^(-λx) P_n), so RK4's quadratures of the sub-step, exact for
    quadratics, integrate the true exponential exactly (see ``RotorActuator.substep``).
    For λ -> 0 the values tend to the point values 1, e^(-λ/2), e^(-λ) (they differ by O(λ³)).
    """
    i0, i1, i2 = _exp_moments(lam)
    a1 = 3.0 * (2.0 * i1 - i0)
    a2 = 5.0 * (6.0 * (i2 - i1) + i0)
    return (i0 - a1 + a2, i0 - 0.5 * a2, i0 + a1 + a2)


class RotorActuator:
    """Four rotors in an X (see the module doc) with speed limits and first-order motor lag.

    ``command(T, τ)``: the commanded body force F = k_T T and torque τ are allocated to squared
    speeds u = M⁻¹ (F, τ) (the exact inverse of the mixing); each rotor's speed command is
    w_cmd,i = clip(sqrt(max(u_i, 0)), w_min, w_max), i.e. the *speeds* are clipped, each
    rotor on its own (no priority between thrust and torque; a negative u_i gives w_min).

    Lag: ẇ_i = (w_cmd,i - w_i) / τ_m with w_cmd held constant (zero-order hold), integrated
    exactly: w_i(t + s) = w_cmd,i + (w_i(t) - w_cmd,i) e^(-s/τ_m).  The speeds therefore stay in
    [w_min, w_max].  The applied wrench is (F, τ) = M (w1², .., w4²), reported as
    (F / k_T, τ): the thrust in the units of the thrust input.

    Within an integrator sub-step of length h the wrench follows exactly
    W(s) = W_cmd + A e^(-s/τ_m) + B e^(-2s/τ_m), with W_cmd = M w_cmd², A = M (2 w_cmd d),
    B = M d², d = w(t) - w_cmd.  ``substep`` hands the integrator, as its start, middle and end
    inputs, the values of the L² projection of W(s) onto the quadratics in s (``projection_weights``)
    rather than the point values W(0), W(h/2), W(h).  RK4's quadratures of a sub-step (Simpson's rule
    for the velocities, the weights of ∫(h - s) W ds for the positions) are exact for quadratics, so
    the impulse of the exponential transients and its first moment are integrated exactly whatever
    h/τ_m (exactly to round-off for a level climb, tests/test_plant_rotors.py).  With a lag much
    faster than the step the plant therefore reproduces the ideal actuator up to the physical lag
    (point values, which RK4 would take as a stage input at the old speed, act as a spurious delay of
    the order of h/6); with a lag much slower than the step (τ_m ≫ h) the projected values differ
    from the point values by O((h/τ_m)³) of the transient and RK4 stays fourth order.  Either way the
    plant is more accurate with these inputs than with point values (about 50 times at τ_m = 25 ms,
    h = 1 ms).

    Initial speeds (``reset``): all four at the hover speed ``hover_rotor_speed``, the equal speeds
    whose thrust carries the weight m g at zero torque (for any initial attitude and velocity),
    so that a hover start does not drop; the command is zero until the first ``command``.
    """

    model = "rotors"
    time_invariant = False

    def __init__(self, params: PlantParameters):
        kf = params.rotor_thrust_coefficient
        km = params.rotor_torque_coefficient
        self._kf = kf
        self._kfa = kf * params.arm_length * math.sqrt(0.5)
        self._km = km
        (f, b, _, z), _, _, _ = allocation_matrix(params)
        self._f, self._b, self._z = f, b, z
        self._kT = params.thrust_coefficient
        self._inv_kT = 1.0 / params.thrust_coefficient
        self._kf_m = kf / params.mass
        self._wmin = params.rotor_speed_min
        self._wmax = params.rotor_speed_max
        self._tau = params.motor_time_constant
        self._hover = (hover_rotor_speed(params),) * 4
        self._h = None
        self.reset()

    # ------------------------------------------------------------------ helpers

    def _wrench(self, u1, u2, u3, u4):
        """(T, τ) = (F / k_T, τ) of the squared speeds u via the mixing matrix."""
        kfa = self._kfa
        return ((u1 + u2 + u3 + u4) * self._kf * self._inv_kT,
                ((u1 + u2 - u3 - u4) * kfa, (u2 + u3 - u1 - u4) * kfa, (u1 - u2 + u3 - u4) * self._km))

    def _set_substep(self, h):
        tau = self._tau
        self._h = h
        self._decay = math.exp(-h / tau)
        self._alpha = projection_weights(h / tau)
        self._beta = projection_weights(2.0 * h / tau)
        self._alpha2 = tuple(2.0 * a for a in self._alpha)

    # ------------------------------------------------------------------ interface

    def reset(self) -> None:
        self._w = self._hover
        self.command(0.0, (0.0, 0.0, 0.0))

    def allocate(self, thrust: float, torque_B) -> tuple:
        """Squared speed commands u = M⁻¹ (k_T T, τ), before the limits (may be negative)."""
        F = self._kT * thrust
        tx, ty, tz = torque_B
        f = self._f * F
        bx = self._b * tx
        by = self._b * ty
        z = self._z * tz
        return (f + bx - by + z, f + bx + by - z, f - bx + by + z, f - bx - by - z)

    def command(self, thrust: float, torque_B) -> None:
        # allocate() and the clipping, inlined (this runs at every plant step).
        F = self._kT * thrust
        tx, ty, tz = torque_B
        f = self._f * F
        bx = self._b * tx
        by = self._b * ty
        z = self._z * tz
        wmin = self._wmin
        wmax = self._wmax
        u = f + bx - by + z
        c1 = wmin if u <= 0.0 else min(max(_sqrt(u), wmin), wmax)
        u = f + bx + by - z
        c2 = wmin if u <= 0.0 else min(max(_sqrt(u), wmin), wmax)
        u = f - bx + by + z
        c3 = wmin if u <= 0.0 else min(max(_sqrt(u), wmin), wmax)
        u = f - bx - by - z
        c4 = wmin if u <= 0.0 else min(max(_sqrt(u), wmin), wmax)
        self._cmd = (c1, c2, c3, c4)
        # rotors whose speed command is at a limit (the allocation asked for less or more)
        self.saturated = (c1 in (wmin, wmax)) + (c2 in (wmin, wmax)) + (c3 in (wmin, wmax)) + (c4 in (wmin, wmax))
        u1 = c1 * c1
        u2 = c2 * c2
        u3 = c3 * c3
        u4 = c4 * c4
        kfa = self._kfa
        s = u1 + u2 + u3 + u4
        tx = (u1 + u2 - u3 - u4) * kfa
        ty = (u2 + u3 - u1 - u4) * kfa
        tz = (u1 - u2 + u3 - u4) * self._km
        self._steady = (s * self._kf * self._inv_kT, tx, ty, tz)
        self._steady_m = (s * self._kf_m, tx, ty, tz)

    @property
    def speed_commands(self) -> tuple:
        """The latched rotor speed commands w_cmd (after the limits), rad/s."""
        return self._cmd

    def rotor_speeds(self) -> tuple:
        return self._w

    def applied(self):
        w1, w2, w3, w4 = self._w
        return self._wrench(w1 * w1, w2 * w2, w3 * w3, w4 * w4)

    def substep(self, h: float):
        if h != self._h:
            self._set_substep(h)
        c1, c2, c3, c4 = self._cmd
        w1, w2, w3, w4 = self._w
        d1 = w1 - c1
        d2 = w2 - c2
        d3 = w3 - c3
        d4 = w4 - c4
        e = self._decay
        self._w = (c1 + d1 * e, c2 + d2 * e, c3 + d3 * e, c4 + d4 * e)
        # W(s) = W_cmd + A e^(-s/τ) + B e^(-2s/τ); A from u = 2 c d, B from u = d².
        p1 = 2.0 * c1 * d1
        p2 = 2.0 * c2 * d2
        p3 = 2.0 * c3 * d3
        p4 = 2.0 * c4 * d4
        q1 = d1 * d1
        q2 = d2 * d2
        q3 = d3 * d3
        q4 = d4 * d4
        kF = self._kf * self._inv_kT
        kfa = self._kfa
        km = self._km
        aT = (p1 + p2 + p3 + p4) * kF
        ax = (p1 + p2 - p3 - p4) * kfa
        ay = (p2 + p3 - p1 - p4) * kfa
        az = (p1 - p2 + p3 - p4) * km
        bT = (q1 + q2 + q3 + q4) * kF
        bx = (q1 + q2 - q3 - q4) * kfa
        by = (q2 + q3 - q1 - q4) * kfa
        bz = (q1 - q2 + q3 - q4) * km
        T, tx, ty, tz = self._steady
        a0, ah, a1 = self._alpha
        b0, bh, b1 = self._beta
        return (
            (T + a0 * aT + b0 * bT, (tx + a0 * ax + b0 * bx, ty + a0 * ay + b0 * by, tz + a0 * az + b0 * bz)),
            (T + ah * aT + bh * bT, (tx + ah * ax + bh * bx, ty + ah * ay + bh * by, tz + ah * az + bh * bz)),
            (T + a1 * aT + b1 * bT, (tx + a1 * ax + b1 * bx, ty + a1 * ay + b1 * by, tz + a1 * az + b1 * bz)),
        )

    def substep_inputs(self, h: float, e):
        """``substep`` returning the kernel stage inputs (see the module doc); same arithmetic."""
        if h != self._h:
            self._set_substep(h)
        c1, c2, c3, c4 = self._cmd
        w1, w2, w3, w4 = self._w
        d1 = w1 - c1
        d2 = w2 - c2
        d3 = w3 - c3
        d4 = w4 - c4
        g = self._decay
        self._w = (c1 + d1 * g, c2 + d2 * g, c3 + d3 * g, c4 + d4 * g)
        p1 = c1 * d1  # the factor 2 of u = 2 c d is in alpha2
        p2 = c2 * d2
        p3 = c3 * d3
        p4 = c4 * d4
        q1 = d1 * d1
        q2 = d2 * d2
        q3 = d3 * d3
        q4 = d4 * d4
        kF = self._kf_m
        kfa = self._kfa
        km = self._km
        aT = (p1 + p2 + p3 + p4) * kF
        ax = (p1 + p2 - p3 - p4) * kfa
        ay = (p2 + p3 - p1 - p4) * kfa
        az = (p1 - p2 + p3 - p4) * km
        bT = (q1 + q2 + q3 + q4) * kF
        bx = (q1 + q2 - q3 - q4) * kfa
        by = (q2 + q3 - q1 - q4) * kfa
        bz = (q1 - q2 + q3 - q4) * km
        T, tx, ty, tz = self._steady_m
        ex, ey, ez, sx, sy, sz = e
        tx += sx
        ty += sy
        tz += sz
        a0, ah, a1 = self._alpha2
        b0, bh, b1 = self._beta
        return (
            (T + a0 * aT + b0 * bT, ex, ey, ez, tx + a0 * ax + b0 * bx, ty + a0 * ay + b0 * by, tz + a0 * az + b0 * bz),
            (T + ah * aT + bh * bT, ex, ey, ez, tx + ah * ax + bh * bx, ty + ah * ay + bh * by, tz + ah * az + bh * bz),
            (T + a1 * aT + b1 * bT, ex, ey, ez, tx + a1 * ax + b1 * bx, ty + a1 * ay + b1 * by, tz + a1 * az + b1 * bz),
        )

    def get_state(self) -> tuple:
        return self._w

    def set_state(self, state) -> None:
        w = finite_vector("actuator_state", state, 4)
        if min(w) < 0.0:
            raise PlantInputError(f"rotor speeds {w!r} must not be negative", "actuator_state", state)
        self._w = w


_MODELS = {IdealActuator.model: IdealActuator, RotorActuator.model: RotorActuator}


def make_actuator(params: PlantParameters):
    """The actuator model named by ``params.actuator_model``."""
    return _MODELS[params.actuator_model](params)
